"""Muscle sets: which muscles of the reference OpenSim model the problem has, each split into
which fibre-type units.

A set is a declaration (`MuscleSet` of `Muscle`s), named by the muscles' names in the reference
model (`gasmed_r`, `soleus_r`, ...). Each muscle's architecture (F0, l0, tendon slack length,
pennation at l0) is read from the reference model's .osim file, its path from the fitted
polynomials (model.muscle_paths); both are scaled per cyclist by the trial's muscle-tendon scale.
A muscle `split` into the problem's fibre slots ("pf1", "pf2": the fibre combination's types,
model.ocp.set_fibres) gives one unit per slot with `shares` of its F0 (the study's rule: equal
shares); a muscle not split is one unit of a fixed fibre type. Units are named `label + slot`
(split) or `label` (not split), so the study's set keeps its units pf1, pf2 and df.

    STUDY            gasmed_r as pf1 + pf2, tibant_r as df (mixed)           (study 2.2, 2.4)
    TRICEPS_SURAE    gasmed_r, gaslat_r and soleus_r, each as pf1 + pf2, tibant_r as df

A set of one's own: a TOML file (`load_muscle_set`), e.g.

    name = "triceps-and-tibpost"
    [[muscle]]
    name = "soleus_r"
    label = "soleus_"
    shares = [0.8, 0.2]          # F0 share of pf1 and pf2; omit for equal shares
    aliases = ["soleus140_r"]    # its name in a cyclist's own scaled model, if different
    [[muscle]]
    name = "tibant_r"
    label = "df"
    fibre = "mixed"              # not split: one unit of this fibre type

A set's `s_meta` (kg m W^-1, eq. 2.4) scales its metabolic term to its activation term: the
scaling rule (model/cost_scaling.py) gives it from the set's reference simulation, and the report
shows the rule's value beside the declared one. A TOML set may give it (`s_meta = 0.03` at the
top); without it the reproduction applies the rule to the set before its metabolic simulations.
"""
from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from model.muscle_tendon_unit import MuscleTendonUnit

#: The reference model (Lai, Arnold & Wakeling 2017 as updated by Uhlrich et al. 2022), whose
#: muscles a set names; shipped with the repository (reference_data/README.md).
REFERENCE_MODEL = Path(__file__).resolve().parents[1] / "reference_data" / "models" / "LaiUhlrich2022.osim"
#: The fibre slots a split muscle's units fill, one per type of the fibre combination.
FIBRE_SLOTS = ("pf1", "pf2")
#: OpenSim's property names of a muscle's architecture, and the MuscleTendonUnit field of each.
OSIM_PROPERTIES = {"F0": "max_isometric_force", "l0": "optimal_fiber_length",
                   "l_ts": "tendon_slack_length", "alpha0": "pennation_angle_at_optimal"}


class MuscleSetError(ValueError):
    """A muscle set that cannot be built; names the set or file and what to change."""


@dataclass(frozen=True)
class Muscle:
    """One muscle of a set.

    name : the muscle's name in the reference model (e.g. "gaslat_r").
    label : prefix of its units' names ("" gives the study's pf1, pf2).
    shares : F0 share of each fibre slot (pf1, pf2) if the muscle is split; () if not.
    fibre : the fixed fibre type ("slow", "mixed", "fast") of a muscle that is not split.
    aliases : the muscle's names in cyclists' own scaled models (e.g. "gaslat140_r").
    """

    name: str
    label: str
    shares: tuple[float, ...] = (0.5, 0.5)
    fibre: str | None = None
    aliases: tuple[str, ...] = ()

    @property
    def split(self) -> bool:
        return bool(self.shares)

    def unit_names(self) -> list[str]:
        return [self.label + s for s in FIBRE_SLOTS[:len(self.shares)]] if self.split else [self.label]


@dataclass(frozen=True)
class MuscleSet:
    """The problem's muscles, in order; each split muscle's units take the fibre combination's
    types, slot by slot."""

    name: str
    muscles: tuple[Muscle, ...]
    description: str = field(default="", compare=False)
    #: eq. 2.4's s_meta for this set (kg m / W; None: not declared, the scaling rule gives it).
    #: Not compared: a simulation that does not read it (min-activation) keys without it
    #: (model.cost_scaling.settings_for_cost)
    s_meta: float | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        check_set(self)

    def muscle(self, name: str) -> Muscle:
        return next(m for m in self.muscles if m.name == name)

    @property
    def split_muscles(self) -> tuple[Muscle, ...]:
        return tuple(m for m in self.muscles if m.split)

    def model_name(self, muscle: str, available: set[str] | frozenset[str]) -> str | None:
        """The muscle's name in a cyclist's own model with muscles `available`: its reference
        name if there, else the first of its aliases there, else None."""
        m = self.muscle(muscle)
        return next((n for n in (m.name, *m.aliases) if n in available), None)


def check_set(s: MuscleSet, where: str = "") -> None:
    """Raise MuscleSetError for a set the problem cannot be built from: no split muscle, a
    share that is not positive or shares not summing to 1, a split that does not fill the fibre
    slots, a muscle both split and given a fixed type, or two units of one name."""
    where = where or f"muscle set {s.name!r}"
    if not s.split_muscles:
        raise MuscleSetError(f"{where}: no muscle is split into fibre types (give one `shares`)")
    names = [u for m in s.muscles for u in m.unit_names()]
    if len(set(names)) != len(names):
        raise MuscleSetError(f"{where}: two units share a name ({', '.join(names)}); give each muscle its own label")
    for m in s.muscles:
        if m.split:
            if len(m.shares) != len(FIBRE_SLOTS):
                raise MuscleSetError(f"{where}: {m.name} has {len(m.shares)} shares; a split muscle "
                                     f"has one per fibre slot ({', '.join(FIBRE_SLOTS)})")
            if min(m.shares) <= 0 or abs(sum(m.shares) - 1.0) > 1e-9:
                raise MuscleSetError(f"{where}: {m.name}'s shares {list(m.shares)} must be positive "
                                     "and sum to 1")
            if m.fibre is not None:
                raise MuscleSetError(f"{where}: {m.name} is split (shares) and has a fixed fibre type "
                                     f"{m.fibre!r}; give one of the two")
        elif m.fibre is None:
            raise MuscleSetError(f"{where}: {m.name} is not split; give its fibre type")


@lru_cache(maxsize=None)
def reference_muscles(path: Path = REFERENCE_MODEL) -> dict[str, MuscleTendonUnit]:
    """Every muscle of an .osim file (plain XML: no OpenSim needed) with its architecture."""
    root = ET.parse(path).getroot()
    out = {}
    for el in root.iter():
        name = el.get("name")
        if name is None or el.find("max_isometric_force") is None:
            continue
        values = {}
        for f, prop in OSIM_PROPERTIES.items():
            node = el.find(prop)
            if node is None:
                break
            values[f] = float(node.text)
        else:
            out[name] = MuscleTendonUnit(name=name, **values)
    return out


def reference_unit(name: str, path: Path = REFERENCE_MODEL) -> MuscleTendonUnit:
    """A muscle's architecture in the reference model, by its name there."""
    muscles = reference_muscles(path)
    if name not in muscles:
        raise MuscleSetError(f"{path.name} has no muscle {name!r}; its muscles are "
                             f"{', '.join(sorted(muscles))}")
    return muscles[name]


def load_muscle_set(path: Path) -> MuscleSet:
    """A set declared in a TOML file (this module's docstring shows one)."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise MuscleSetError(f"{path}: {exc}") from exc
    entries = data.get("muscle")
    if not isinstance(entries, list) or not entries:
        raise MuscleSetError(f"{path}: no [[muscle]] tables")
    known = {"name", "label", "shares", "fibre", "aliases"}
    muscles = []
    for k, e in enumerate(entries):
        if set(e) - known or "name" not in e:
            raise MuscleSetError(f"{path}: muscle {k + 1} has keys {sorted(e)}; a muscle takes "
                                 f"{', '.join(sorted(known))} (name is required)")
        shares = () if "fibre" in e and "shares" not in e else tuple(float(x) for x in e.get("shares", (0.5, 0.5)))
        muscles.append(Muscle(name=e["name"], label=e.get("label", e["name"].removesuffix("_r") + "_"),
                              shares=shares, fibre=e.get("fibre"), aliases=tuple(e.get("aliases", ()))))
    try:
        s_meta = data.get("s_meta")
        if s_meta is not None and not (isinstance(s_meta, (int, float)) and s_meta > 0):
            raise MuscleSetError(f"s_meta = {s_meta!r}: give a positive number (kg m / W), or leave it "
                                 "out for the scaling rule's")
        s = MuscleSet(name=str(data.get("name", Path(path).stem)), muscles=tuple(muscles),
                      description=str(data.get("description", "")),
                      s_meta=None if s_meta is None else float(s_meta))
    except MuscleSetError as exc:
        raise MuscleSetError(f"{path}: {exc}") from exc
    try:
        check_available(s)
    except MuscleSetError as exc:
        raise MuscleSetError(f"{path}: {exc}") from exc
    return s


def drives_the_knee(s: MuscleSet) -> bool:
    """Whether the set has a muscle that acts at the knee alone or with the hip (not at the
    ankle: the vasti, rectus femoris, the hamstrings), so that it can drive the knee without its
    ideal actuator (model.defaults.KNEE_SUPPORTS); the gastrocnemii alone cannot extend it."""
    from model.muscle_paths import load_paths
    paths = load_paths()
    return any("knee_flexion" in paths[m.name].coordinates and "ankle_dorsiflexion" not in paths[m.name].coordinates
               for m in s.muscles if m.name in paths)


def check_available(s: MuscleSet) -> None:
    """Raise MuscleSetError unless every muscle of the set is in the reference model and has a
    fitted path (model.muscle_paths)."""
    from model.muscle_paths import load_paths
    for m in s.muscles:
        reference_unit(m.name)  # raises, naming the model's muscles, for a name it does not have
        if m.name not in load_paths():
            raise MuscleSetError(f"{m.name} has no fitted path; add it to MUSCLES in "
                                 "pipelines/refit/path_coefficients.py and run `python -m pipelines.refit."
                                 f"muscle_paths --muscles {m.name}` (needs the opensim extra)")

