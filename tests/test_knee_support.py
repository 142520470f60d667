"""The knee driven by its muscles (ModelSettings.knee "muscles") beside the study's ideal actuator:
the setting's choices, the prescribed hip joint the hip-crossing paths read, and, solved, the
knee's reserve near zero where the muscles suffice and carrying the demand where they cannot."""
from dataclasses import replace

import numpy as np
import pytest

from model.defaults import DEFAULT_SETTINGS, LEG_MUSCLES, MIXED, STUDY_MUSCLES, ModelSettings
from model.ocp import build_model, build_problem, set_trial
from pipelines.study.one_simulation import add_knee_support, load_inputs
from solving.solution import solve

LEG = replace(DEFAULT_SETTINGS, muscles=LEG_MUSCLES, knee="muscles")
TRIAL = "C01_60rpm_13Nm"


def test_the_knee_setting_takes_only_its_choices():
    with pytest.raises(ValueError, match="actuator, muscles"):
        ModelSettings(knee="spring")


def test_the_leg_set_splits_the_plantarflexors_and_gives_each_knee_muscle_one_mixed_unit():
    split = {m.name for m in LEG_MUSCLES.split_muscles}
    assert split == {"gasmed_r", "gaslat_r", "soleus_r"}
    knee = [m for m in LEG_MUSCLES.muscles if m.name not in split | {"tibant_r"}]
    assert {m.name for m in knee} == {"vasmed_r", "vasint_r", "vaslat_r", "recfem_r", "bflh_r", "bfsh_r",
                                      "semimem_r", "semiten_r"}
    assert all(m.fibre == MIXED.name and m.unit_names() == [m.name.removesuffix("_r")] for m in knee)


def test_the_study_model_has_no_knee_reserve_term():
    m = build_model("slow-fast", "act", nodes=10)
    assert not hasattr(m, "J_knee_reserve")
    leg = build_model("slow-fast", "act", nodes=10, settings=LEG)
    assert any(term is leg.J_knee_reserve for term in leg.J.expr.args)


def test_the_hip_joint_is_the_thighs_flexion_less_the_trials_pelvis_tilt(virtual_lab):
    """The hip joint's angle the paths read is the recorded thigh flexion less the pelvis tilt: the
    seated constant (-6.19 deg) for a recording without a pelvis, and a trial's own where its
    metadata gives one (a copy whose tilt says otherwise moves every node by the difference)."""
    root, _ = virtual_lab
    trial, cyclist = load_inputs(root / "processed", TRIAL)
    m = build_problem(trial, cyclist, "slow-fast", "act", settings=LEG)
    thigh = trial.grid["hip_flexion_rad"].to_numpy()
    q_hip = np.array([m.q_hip[t].value for t in m.nodes])
    np.testing.assert_allclose(q_hip, thigh - np.radians(-6.19), atol=1e-12)
    # its rate: the forward differences the discretised problem moves by (the last node's
    # extrapolated), as the knee's and ankle's, and within the recorded rate's spread of it
    h = trial.meta["duration_s"] / (len(m.nodes) - 1)
    u_hip = np.array([m.u_hip[t].value for t in m.nodes])
    np.testing.assert_allclose(u_hip[:-1], np.diff(q_hip) / h, atol=1e-9)
    np.testing.assert_allclose(u_hip[-1], 2 * u_hip[-2] - u_hip[-3], atol=1e-9)
    assert np.abs(u_hip - trial.grid["hip_flexion_dot_rad_s"]).max() < 0.5
    tilted = replace(trial, meta={**trial.meta, "pelvis_tilt_rad": 0.3})
    set_trial(m, tilted, cyclist)
    np.testing.assert_allclose([m.q_hip[t].value for t in m.nodes], thigh - 0.3, atol=1e-12)
    # a recording that measured its pelvis: the grid's tilt and rate, node by node, over the metadata's
    wave = 0.1 * np.sin(np.linspace(0.0, 2 * np.pi, len(trial.grid)))
    measured = replace(tilted, grid=trial.grid.assign(pelvis_tilt_rad=wave))
    set_trial(m, measured, cyclist)
    np.testing.assert_allclose([m.q_hip[t].value for t in m.nodes], thigh - wave, atol=1e-12)
    np.testing.assert_allclose([m.u_hip[t].value for t in m.nodes][:-1], np.diff(thigh - wave) / h, atol=1e-9)


def _solved(root, settings):
    trial, cyclist = load_inputs(root / "processed", TRIAL)
    m = build_problem(trial, cyclist, "slow-fast", "act", settings=settings)
    r = solve(m)
    add_knee_support(r, m)
    return r


@pytest.mark.slow
def test_the_knee_reserve_is_near_zero_where_the_muscles_suffice_and_carries_what_they_cannot(virtual_lab):
    """With the leg's knee muscles the reserve gives under 5 % of the net knee torque; with the
    study's muscles (the gastrocnemius flexes the knee and nothing extends it) it must give all
    of the knee's extension, wherever the net torque extends the knee, and so many times the leg's
    share. Both reach Ipopt's optimum and track the recording: the leg as closely as the ankle
    (under 2 deg), the study's set, whose reserve pays for the knee's whole extension, within
    the angle errors Hicks et al. (2015) accept (under 5 deg RMS; at 1 N m optimal torque it
    left the knee by 7.8 deg, model.defaults.KNEE_RESERVE), so the reserve closes the dynamics
    rather than moving the knee."""
    root, _ = virtual_lab
    leg = _solved(root, LEG)
    weak = _solved(root, replace(DEFAULT_SETTINGS, muscles=STUDY_MUSCLES, knee="muscles"))
    for r in (leg, weak):
        assert r.ok, r.message
        assert r.terms["knee_support"] == "muscles"
    err = {name: np.degrees(np.abs(r.series.knee_angle_rad - r.series.knee_angle_exp_rad))
           for name, r in (("leg", leg), ("weak", weak))}
    assert err["leg"].max() < 2.0, err["leg"].max()
    assert np.sqrt(np.mean(err["weak"] ** 2)) < 5.0, err["weak"]
    print("knee reserve share: leg", leg.terms["knee_reserve_share"], "study's muscles", weak.terms["knee_reserve_share"])
    assert leg.terms["knee_reserve_share"] < 0.05
    assert weak.terms["knee_reserve_share"] > 5 * leg.terms["knee_reserve_share"]
    s = weak.series
    assert (s.knee_muscle_torque_nm >= -1e-6).all()  # the gastrocnemius only flexes the knee
    net = s.knee_muscle_torque_nm + s.knee_actuator_nm
    extends = net < -1.0  # N m, knee flexion positive: extension torque
    assert extends.sum() > 5
    assert (s.knee_actuator_nm[extends] <= net[extends] + 1e-6).all()
    # with the leg's muscles the extensors give that extension instead: 90 % of it at least
    s = leg.series
    net = s.knee_muscle_torque_nm + s.knee_actuator_nm
    extends = net < -1.0
    assert extends.sum() > 5
    assert (-s.knee_muscle_torque_nm[extends]).sum() > 0.9 * (-net[extends]).sum()


class _Markers:
    """A stand-in recording: marker trajectories by name (n, 3), m, on a marker clock."""

    def __init__(self, tracks: dict, rate: float = 100.0):
        self.tracks = tracks
        self.marker_time = np.arange(len(next(iter(tracks.values())))) / rate

    def marker(self, name):
        return self.tracks[name]


def test_the_pelvis_tilt_is_the_clusters_rotation_about_z_from_the_static_pose():
    """Pelvis markers (anterior spines in front of posterior ones) turned about the ground's z
    by a known angle over a trial: the tilt recovered at every frame, positive where the front
    rises (OpenSim's pelvis_tilt, the thigh's flexion sign), and on a copy tilted the other way
    the sign follows the data; a marker set without a pelvis gives no tilt."""
    from types import SimpleNamespace
    from pipelines.processing.pelvis import pelvis_columns, pelvis_tilt
    spines = {"rasi": (0.12, 0.0, 0.12), "lasi": (0.12, 0.0, -0.12), "rpsi": (-0.05, 0.04, 0.05),
              "lpsi": (-0.05, 0.04, -0.05)}
    ms = SimpleNamespace(markers=[SimpleNamespace(name=n, segment="pelvis") for n in spines]
                         + [SimpleNamespace(name="rth1", segment="thigh")])
    centre = np.array([0.1, 0.9, 0.05])
    static = _Markers({n: np.tile(centre + p, (5, 1)) for n, p in spines.items()})
    angle = np.radians(10.0) * np.sin(np.linspace(0, 2 * np.pi, 101))

    def turned(sign):
        c, s = np.cos(sign * angle), np.sin(sign * angle)
        return _Markers({n: centre + np.stack([c * p[0] - s * p[1], s * p[0] + c * p[1], np.full_like(c, p[2])], 1)
                         for n, p in spines.items()})

    np.testing.assert_allclose(pelvis_tilt(static, turned(1), ms), angle, atol=1e-9)
    np.testing.assert_allclose(pelvis_tilt(static, turned(-1), ms), -angle, atol=1e-9)
    k = int(np.argmax(angle))
    assert turned(1).marker("rasi")[k, 1] > centre[1]  # the anterior spine has risen where the tilt is largest
    cols = pelvis_columns(static, turned(1), ms, turned(1).marker_time[10:90])
    np.testing.assert_allclose(cols["pelvis_tilt_rad"], angle[10:90], atol=1e-9)
    no_pelvis = SimpleNamespace(markers=[SimpleNamespace(name="rth1", segment="thigh")])
    assert pelvis_tilt(static, turned(1), no_pelvis) is None and pelvis_columns(static, turned(1), no_pelvis, angle) == {}
