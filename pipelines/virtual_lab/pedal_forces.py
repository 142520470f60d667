"""Pedal forces of the virtual cyclist, shaped from measured profiles (Kautz et al. 1991).

The measured profiles are the force of the foot on the pedal, normal and tangential to the pedal
surface, over one revolution. Each cyclist's shape is a random convex blend of the ten
measured cyclists of one workload group; each trial scales it so that the right leg delivers half
of the condition's mean crank torque (bilateral symmetry: the left leg is the same profile half
a revolution later) and varies it a little from cycle to cycle.

Recorded components (the study's pedals): the force of the foot on the pedal, **normal** to the
crank arm (positive in the direction the pedal moves, so it drives the crank) and **radial**
along the crank arm (positive outwards, away from the crank centre). Units: N.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from pipelines.recordings.reference_data import kautz_dir


#: the measured profiles: reference_data/kautz1991 in the repository (see its README for licence
#: and source), or the folder named by $REFERENCE_DATA
KAUTZ_DIR = kautz_dir()


@dataclass(frozen=True)
class PedalProfile:
    """Force of the foot on the pedal in the pedal frame over one revolution, as periodic
    splines of crank angle (rad): `normal` along the pedal's normal (up from the pedal surface,
    so pushing down is negative), `tangential` along the pedal surface, towards the toes."""

    normal: CubicSpline
    tangential: CubicSpline

    def __call__(self, theta) -> tuple[np.ndarray, np.ndarray]:
        theta = np.mod(theta, 2 * np.pi)
        return self.normal(theta), self.tangential(theta)


def load_kautz(folder: Path = KAUTZ_DIR) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """{group: (normal (10, 101), tangential (10, 101))} in N, 0..360 degrees in 3.6-degree steps."""
    out = {}
    files = [folder / "Kautz1991a.csv", folder / "Kautz1991b.csv"]
    for f in files:
        if not f.is_file():
            raise FileNotFoundError(f"{f}: measured pedal-force profiles not found; the virtual "
                                    "lab reads them from the repository's reference_data/kautz1991 "
                                    "(restore it with git checkout), or REFERENCE_DATA=<folder "
                                    "holding kautz1991/>")
    a, b = (np.loadtxt(f, delimiter=",") for f in files)
    for g in np.unique(a[:, 0]).astype(int):
        out[g] = (a[a[:, 0] == g, 1:], b[b[:, 0] == g, 1:])
    return out


def cyclist_profile(rng: np.random.Generator, group: int,
                    kautz: dict[int, tuple[np.ndarray, np.ndarray]]) -> PedalProfile:
    """A random convex blend (flat Dirichlet weights) of the group's measured profiles."""
    normal, tangential = kautz[group]
    w = rng.dirichlet(np.ones(normal.shape[0]))
    theta = np.linspace(0.0, 2 * np.pi, normal.shape[1])
    n, t = w @ normal, w @ tangential
    n[-1], t[-1] = n[0], t[0]  # the file repeats 0 degrees at 360; make it exactly periodic
    return PedalProfile(CubicSpline(theta, n, bc_type="periodic"),
                        CubicSpline(theta, t, bc_type="periodic"))


def pedal_to_crank(normal, tangential, pedal_angle, theta) -> tuple[np.ndarray, np.ndarray]:
    """Rotate a pedal-frame force into the crank frame: (normal-to-crank, radial) components.

    The pedal's x axis is at `pedal_angle` above the horizontal (rad), its normal at +90 degrees;
    the crank points at theta from top dead centre (spindle at (sin theta, cos theta) L)."""
    fx = tangential * np.cos(pedal_angle) - normal * np.sin(pedal_angle)
    fy = tangential * np.sin(pedal_angle) + normal * np.cos(pedal_angle)
    f_normal = fx * np.cos(theta) - fy * np.sin(theta)
    f_radial = fx * np.sin(theta) + fy * np.cos(theta)
    return f_normal, f_radial
