"""The study's pedalling conditions (study 2.5), and how trials are named after them."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Condition:
    """One pedalling condition: cadence (rpm), nominal mean crank torque (N m), mean power (W).

    The study names conditions by cadence and torque and reports their mean powers; at 60 and
    140 rpm the rounded torque label and the power disagree by 2-5 % (80 W at 60 rpm is
    12.7 N m, 200 W at 140 rpm is 13.6 N m). Power, given to three figures, is taken as the
    condition's target; `target_torque_nm` is the torque that delivers it.
    """

    cadence_rpm: float
    torque_nm: float
    power_w: float

    @property
    def label(self) -> str:
        return f"{self.cadence_rpm:g}rpm_{self.torque_nm:g}Nm"

    @property
    def omega(self) -> float:
        """Mean crank angular velocity, rad/s."""
        return 2.0 * math.pi * self.cadence_rpm / 60.0

    @property
    def target_torque_nm(self) -> float:
        return self.power_w / self.omega

    @property
    def in_study(self) -> bool:
        """One of the study's six conditions (the named set behind Table 1)."""
        return CONDITIONS_BY_LABEL.get(self.label) == self


CONDITIONS: tuple[Condition, ...] = (
    Condition(60, 44, 275), Condition(60, 13, 80), Condition(80, 14, 115),
    Condition(100, 13, 135), Condition(120, 13, 165), Condition(140, 13, 200),
)
CONDITIONS_BY_LABEL = {c.label: c for c in CONDITIONS}


def condition_from_label(label: str, where: str = "") -> Condition:
    """The condition called `label` (e.g. '60rpm_44Nm'); a clear error if there is none."""
    try:
        return CONDITIONS_BY_LABEL[label]
    except KeyError:
        raise ValueError(f"{where + ': ' if where else ''}unknown condition {label!r}; the study's "
                         f"conditions are {', '.join(CONDITIONS_BY_LABEL)}") from None


def find_condition(cadence_rpm: float, torque_nm: float, where: str = "") -> Condition:
    """The condition with this cadence and torque label; a clear error if there is none."""
    for c in CONDITIONS:
        if math.isclose(c.cadence_rpm, cadence_rpm) and math.isclose(c.torque_nm, torque_nm):
            return c
    raise ValueError(f"{where + ': ' if where else ''}no condition at {cadence_rpm:g} rpm / "
                     f"{torque_nm:g} N m; the study's conditions are "
                     f"{', '.join(CONDITIONS_BY_LABEL)}")


def condition_for(cadence_rpm: float, torque_nm: float, power_w: float | None = None) -> Condition:
    """The study's condition at this cadence and torque label if there is one, otherwise a
    condition of its own (power = torque x crank angular velocity, unless given): any cadence and
    torque may be recorded; only the study's six make Table 1."""
    for c in CONDITIONS:
        if math.isclose(c.cadence_rpm, cadence_rpm) and math.isclose(c.torque_nm, torque_nm):
            return c
    power = power_w if power_w is not None else torque_nm * 2.0 * math.pi * cadence_rpm / 60.0
    return Condition(float(cadence_rpm), float(torque_nm), float(power))
