"""Force-length, force-velocity and the rigid-tendon geometry, against analytic values."""
import math

import numpy as np
import pytest

from conftest import assert_c2_at, central_derivatives, nl_value_and_derivatives
from model.curves import (active_force_length, c2_tail, force_velocity,
                          hill_derivatives_at_zero, passive_force_length)
from model.defaults import DEFAULT_CURVES, FIBRE_TYPES, GASMED, TIBANT
from model.force import fibre_force, tendon_force
from model.muscle_tendon_unit import cos_pennation, fibre_length, fibre_velocity

KS = sorted({f.k for f in FIBRE_TYPES.values()})


@pytest.mark.parametrize("k", KS)
def test_force_velocity_at_analytic_points(k):
    # Hill/Otten: F/F0 = (1 - v)/(1 + v/k)
    for v, expected in [(0.0, 1.0), (1.0, 0.0), (0.5, 0.5 / (1 + 0.5 / k)),
                        (0.25, 0.75 / (1 + 0.25 / k)), (k, (1 - k) / 2)]:
        assert force_velocity(v, k) == pytest.approx(expected, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("k", KS)
def test_force_velocity_is_c2_across_zero_and_matches_hill_derivatives(k):
    d1, d2 = assert_c2_at(lambda v: force_velocity(v, k), 0.0)
    _, h1, h2 = hill_derivatives_at_zero(k)
    assert d1 == pytest.approx(-(k + 1) / k, rel=1e-3) and h1 == pytest.approx(-(k + 1) / k)
    assert d2 == pytest.approx(2 * (k + 1) / k**2, rel=1e-2)


@pytest.mark.parametrize("k", KS)
def test_lengthening_branch_rises_monotonically_to_its_asymptote(k):
    v = -np.logspace(-4, 3, 200)
    f = force_velocity(v, k)
    assert np.all(np.diff(f) > 0)  # v decreasing: more lengthening, more force
    assert np.all((f > 1) & (f < DEFAULT_CURVES.fv_ecc_max))
    assert force_velocity(-1e6, k) == pytest.approx(DEFAULT_CURVES.fv_ecc_max, rel=1e-4)


def test_c2_tail_rejects_impossible_continuations():
    with pytest.raises(ValueError, match="no monotone C2 tail"):
        c2_tail(0.5, f0=1.0, df0=+1.0, d2f0=0.0, f_inf=0.5)  # rising towards a lower asymptote


def test_the_c2_check_detects_a_curvature_jump():
    # a C1 function whose second derivative jumps at 0 must fail the helper the tests rely on
    with pytest.raises(AssertionError, match="second derivative"):
        assert_c2_at(lambda x: np.where(x > 0, x**2, 0.0) + x, 0.0)


def test_active_force_length_peaks_at_one_with_gaussian_width():
    assert active_force_length(1.0) == 1.0
    half = 1 + math.sqrt(DEFAULT_CURVES.gamma * math.log(2))
    assert active_force_length(half) == pytest.approx(0.5, rel=1e-12)
    assert active_force_length(2 - half) == pytest.approx(0.5, rel=1e-12)
    l = np.linspace(0.3, 1.7, 101)
    assert np.argmax(active_force_length(l)) == 50


#: De Groote et al. (2016)'s passive curve with OpenSim 4's offset, at chosen normalised fibre
#: lengths, as OpenSim 4.6 computes it (DeGrooteFregly2016Muscle.calcPassiveForceMultiplier,
#: kPE = 4, e0 = 0.6, minimum normalised length 0.2); typed here, not computed by our code
PASSIVE_OPENSIM = {0.2: 0.0, 0.6: 0.0011843115377828464, 1.0: 0.01822882382007152,
                   1.3: 0.13525881677781024, 1.6: 1.0}


def test_passive_force_length_at_published_points():
    for l, expected in PASSIVE_OPENSIM.items():
        assert passive_force_length(l) == pytest.approx(expected, rel=1e-9, abs=1e-15), l
    # by hand from De Groote et al. 2016, f = (exp(kPE (l - 1)/e0) - c)/(exp(kPE) - c) with
    # c = exp(kPE (0.2 - 1)/e0): f(1) = (1 - exp(-16/3))/(exp(4) - exp(-16/3))
    assert passive_force_length(1.0) == pytest.approx((1 - math.exp(-16 / 3)) / (math.exp(4) - math.exp(-16 / 3)), rel=1e-12)
    l = np.linspace(DEFAULT_CURVES.l_min, 1.8, 200)
    assert np.all(np.diff(passive_force_length(l)) > 0)


def test_passive_force_length_against_opensim(in_opensim):
    from opensim_leg import opensim_passive_force_multiplier
    lengths = [float(l) for l in np.linspace(0.3, 1.7, 15)]
    for l, theirs in zip(lengths, in_opensim(opensim_passive_force_multiplier, lengths)):
        assert passive_force_length(l) == pytest.approx(theirs, rel=1e-9)


@pytest.mark.parametrize("mtu", [GASMED, TIBANT], ids=lambda m: m.name)
def test_rigid_tendon_geometry(mtu):
    l_mt0 = mtu.l_ts + mtu.l0 * math.cos(mtu.alpha0)
    assert fibre_length(l_mt0, mtu) == pytest.approx(mtu.l0, rel=1e-12)
    assert cos_pennation(l_mt0, mtu) == pytest.approx(math.cos(mtu.alpha0), rel=1e-12)
    # constant thickness: l sin(alpha) = l0 sin(alpha0) at any length
    for l_mt in (l_mt0 - 0.02, l_mt0 + 0.03):
        l = fibre_length(l_mt, mtu)
        sin_a = math.sqrt(1 - cos_pennation(l_mt, mtu) ** 2)
        assert l * sin_a == pytest.approx(mtu.l0 * math.sin(mtu.alpha0), rel=1e-12)
    # fibre velocity is the time derivative of fibre length along l_mt(t) = l_mt0 + 0.1 sin(3t)
    t, h = 0.4, 1e-6
    l_mt = lambda t: l_mt0 + 0.1 * math.sin(3 * t)  # noqa: E731
    dl_dt = (fibre_length(l_mt(t + h), mtu) - fibre_length(l_mt(t - h), mtu)) / (2 * h)
    assert fibre_velocity(l_mt(t), 0.3 * math.cos(3 * t), mtu) == pytest.approx(dl_dt, rel=1e-7)


@pytest.mark.parametrize("fibre", FIBRE_TYPES.values(), ids=lambda f: f.name)
def test_fibre_force_is_F0_isometric_at_l0_and_passive_only_at_V0(fibre):
    F_iso = fibre_force(1.0, GASMED.l0, 0.0, GASMED, fibre)
    passive = GASMED.F0 * passive_force_length(1.0)
    assert F_iso - passive == pytest.approx(GASMED.F0, rel=1e-12)
    v_at_V0 = -fibre.V0 * GASMED.l0  # shortening at V0
    assert fibre_force(1.0, GASMED.l0, v_at_V0, GASMED, fibre) == pytest.approx(passive, rel=1e-9)
    l_mt0 = GASMED.l_ts + GASMED.l0 * math.cos(GASMED.alpha0)
    assert tendon_force(1.0, l_mt0, 0.0, GASMED, fibre) == pytest.approx(
        F_iso * math.cos(GASMED.alpha0), rel=1e-12)


CURVES_OF_ONE_VARIABLE = {
    "force_velocity_slow": lambda x: force_velocity(x, 0.18),
    "force_velocity_fast": lambda x: force_velocity(x, 0.25),
    "active_force_length": lambda x: active_force_length(1 + x),
    "passive_force_length": lambda x: passive_force_length(1 + x),
}


@pytest.mark.parametrize("name", CURVES_OF_ONE_VARIABLE)
@pytest.mark.parametrize("x0", [-0.3, -1e-3, 1e-3, 0.4, 0.9])
def test_what_ipopt_sees_equals_the_numpy_curve(name, x0):
    f = CURVES_OF_ONE_VARIABLE[name]
    value, d1, d2 = nl_value_and_derivatives(f, x0)
    fd1, fd2 = central_derivatives(f, x0, 1e-5)
    assert value == pytest.approx(f(x0), rel=1e-12)
    assert d1 == pytest.approx(fd1, rel=1e-6, abs=1e-9)
    assert d2 == pytest.approx(fd2, rel=1e-3, abs=1e-6)


def test_the_lengthening_branch_is_the_cited_one():
    """Typed from the sources, not read from the code's constants: the branch rises to Thelen's
    (2003) maximum lengthening force, Flen = 1.8 F0, and its shape is the documented C2 rational
    tail 1.8 - 0.8 / (1 + b u + c u^2) in u = -v, b and c matching the Hill branch's slope and
    curvature at v = 0 (docs/modelling-choices.md). For k = 0.25: Hill's slope -(k+1)/k = -5
    and curvature 2(k+1)/k^2 = 40, so b = 5/0.8 = 6.25 and c = b^2 + 40/1.6 = 64.0625."""
    from model.curves import force_velocity
    assert force_velocity(-1e7, 0.25) == pytest.approx(1.8, abs=1e-6)
    assert force_velocity(-0.5, 0.25) == pytest.approx(1.8 - 0.8 / (1 + 6.25 * 0.5 + 64.0625 * 0.25), rel=1e-12)
    assert force_velocity(-0.05, 0.25) == pytest.approx(1.8 - 0.8 / (1 + 6.25 * 0.05 + 64.0625 * 0.0025), rel=1e-12)
