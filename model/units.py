"""The problem's muscle-tendon units: which units a muscle set gives (model.muscle_sets), with
their architecture, fibre types and shares of F0. Plain numbers, no Pyomo: a batch lists and
orders its jobs by their units without building a model (pipelines.study.batch), and
model.ocp declares one set of equations per unit."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from model.defaults import FIBRE_TYPES, STUDY_MUSCLES
from model.fibres import FibreType
from model.muscle_sets import FIBRE_SLOTS, MuscleSet, MuscleSetError, reference_unit
from model.muscle_tendon_unit import MuscleTendonUnit


@dataclass(frozen=True)
class Unit:
    """One muscle-tendon unit of the problem: its architecture (its muscle's, scaled to the
    cyclist, with its share of the muscle's F0), fibre type, the fibre slot it fills ("pf1",
    "pf2"; None for a muscle not split into fibre types) and its muscle's path (the muscle's
    name in the reference model)."""

    name: str
    mtu: MuscleTendonUnit
    fibre: FibreType
    path: str
    slot: str | None = None


def problem_units(fibres: Sequence[FibreType], mtu_scale: float,
                  plantarflexor_F0: float | None = None,
                  muscles: MuscleSet = STUDY_MUSCLES) -> list[Unit]:
    """The units of a muscle set (model.muscle_sets), in its order: each split muscle as one
    unit per fibre slot with its share of the muscle's F0 and that slot's fibre type, each other
    muscle as one unit of its fixed type. `plantarflexor_F0` (N: the strength setting) replaces
    the F0 of a set's one split muscle."""
    split = muscles.split_muscles
    if plantarflexor_F0 and len(split) != 1:
        raise MuscleSetError(f"muscle set {muscles.name!r}: the strength setting gives one split muscle "
                             f"more F0, and this set has {len(split)}")
    units = []
    for mus in muscles.muscles:
        mtu = reference_unit(mus.name).scaled(mtu_scale)
        if not mus.split:
            units.append(Unit(mus.label, mtu, FIBRE_TYPES[mus.fibre], mus.name))
            continue
        if len(fibres) != len(mus.shares):
            raise ValueError(f"{len(fibres)} fibre types for {mus.name}'s {len(mus.shares)} fibre-type units")
        mtu = mtu.with_force(plantarflexor_F0) if plantarflexor_F0 else mtu
        for name, share, f, slot in zip(mus.unit_names(), mus.shares, fibres, FIBRE_SLOTS):
            units.append(Unit(name, mtu.with_force(mtu.F0 * share), f, mus.name, slot))
    return units
