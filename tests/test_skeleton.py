"""The skeleton check of tests/test_ocp.py is sharp: the equations of motion with one inertial
term removed miss the pipeline's inverse dynamics by far more than the 2e-3 N m that test allows.

Each case zeroes one property of the cyclist's leg and compares the skeleton's generalised forces
on the processed motion with the pipeline's Newton-Euler inverse dynamics (which keeps the true
leg). The foot's moment of inertia is the smallest of them (of order 1e-3 kg m^2, times angular
accelerations of tens of rad/s^2 while pedalling fast).
"""
from dataclasses import replace

import numpy as np
import pytest

from model.skeleton import generalised_forces, thigh_inputs
from pipelines.study.one_simulation import load_inputs

SKELETON_TOLERANCE_NM = 2e-3  # the RMS that tests/test_ocp.py allows


def _rms(trial, leg):
    q, qd, qdd, F = trial.arrays()
    tau = generalised_forces(q[:, 6:8], qd[:, 6:8], qdd[:, 6:8], thigh_inputs(q, qd, qdd, leg, F), leg)
    ref = trial.grid[["load_knee_flexion_Nm", "load_ankle_dorsiflexion_Nm"]].to_numpy()
    return np.sqrt(np.mean((tau - ref) ** 2, axis=0))


def _without(leg, segment, field):
    seg = leg.segment(segment)
    value = getattr(seg, field)
    zero = tuple(0.0 for _ in value) if isinstance(value, tuple) else 0.0
    return replace(leg, **{segment: replace(seg, **{field: zero})})


@pytest.mark.parametrize("segment, field", [("foot", "inertia"), ("shank", "inertia"),
                                            ("foot", "mass"), ("shank", "mass")])
def test_a_missing_inertial_term_exceeds_the_skeleton_tolerance(virtual_lab, segment, field):
    trial, subject = load_inputs(virtual_lab[0] / "processed", "C02_140rpm_13Nm")
    exact = _rms(trial, subject.leg)
    broken = _rms(trial, _without(subject.leg, segment, field))
    print(segment, field, "RMS knee, ankle: true leg", exact, "without it", broken)
    assert np.all(exact < SKELETON_TOLERANCE_NM)
    assert broken.max() > 10 * SKELETON_TOLERANCE_NM
