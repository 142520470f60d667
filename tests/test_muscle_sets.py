"""Muscle sets: the declarations, their parameters from the reference model, a set of one's own
in TOML, and the errors a wrong one gets."""
from __future__ import annotations

from dataclasses import replace

import pytest

from model.defaults import (DEFAULT_SETTINGS, FAST, MIXED, MUSCLE_SETS, SLOW, STUDY_MUSCLES, TRICEPS_SURAE,
                            TRICEPS_SURAE_F0, muscle_set)
from model.muscle_paths import load_paths
from model.muscle_sets import MuscleSetError, load_muscle_set, reference_unit
from model.ocp import build_model
from model.units import problem_units

#: the reference model's values as OpenSim 4.6 reads them (Model.getMuscles(): max isometric
#: force N, optimal fibre length m, tendon slack length m, pennation at optimal rad)
OPENSIM_VALUES = {"gasmed_r": (3115.5147540983598, 0.059, 0.387, 0.16568155),
                  "gaslat_r": (1575.0590163934401, 0.069, 0.374, 0.21022682),
                  "soleus_r": (6194.8426229508204, 0.044, 0.28135, 0.38142888),
                  "tibant_r": (1227.4524590163901, 0.0683, 0.2404610263707892, 0.19518281)}


@pytest.mark.parametrize("name", sorted(OPENSIM_VALUES))
def test_architecture_is_the_reference_models(name):
    u = reference_unit(name)
    assert (u.F0, u.l0, u.l_ts, u.alpha0) == pytest.approx(OPENSIM_VALUES[name], rel=1e-9)


def test_every_muscle_of_the_named_sets_has_a_fitted_path():
    for s in MUSCLE_SETS.values():
        for m in s.muscles:
            assert m.name in load_paths(), (s.name, m.name)
    assert set(load_paths()["gaslat_r"].coordinates) == {"knee_flexion", "ankle_dorsiflexion"}  # biarticular
    assert load_paths()["soleus_r"].coordinates == ("ankle_dorsiflexion",)


def test_the_study_set_keeps_the_studys_units():
    units = problem_units((SLOW, FAST), 1.0, None, STUDY_MUSCLES)
    assert [(u.name, u.path, u.fibre, u.slot) for u in units] == [
        ("pf1", "gasmed_r", SLOW, "pf1"), ("pf2", "gasmed_r", FAST, "pf2"), ("df", "tibant_r", MIXED, None)]
    assert units[0].mtu.F0 == units[1].mtu.F0 == reference_unit("gasmed_r").F0 / 2
    assert DEFAULT_SETTINGS.muscles == STUDY_MUSCLES


def test_the_triceps_surae_splits_each_muscle_by_its_own_F0():
    units = {u.name: u for u in problem_units((SLOW, FAST), 1.1, None, TRICEPS_SURAE)}
    assert sorted(units) == sorted(["gasmed_pf1", "gasmed_pf2", "gaslat_pf1", "gaslat_pf2",
                                    "soleus_pf1", "soleus_pf2", "df"])
    for m in ("gasmed", "gaslat", "soleus"):
        ref = reference_unit(f"{m}_r")
        assert units[f"{m}_pf1"].fibre == SLOW and units[f"{m}_pf2"].fibre == FAST
        assert units[f"{m}_pf1"].mtu.F0 + units[f"{m}_pf2"].mtu.F0 == pytest.approx(ref.F0)
        assert units[f"{m}_pf1"].mtu.l0 == pytest.approx(1.1 * ref.l0)  # scaled as today
    assert sum(u.mtu.F0 for u in units.values() if u.slot) == pytest.approx(TRICEPS_SURAE_F0)


def test_a_set_of_ones_own_in_toml(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text('name = "mine"\n'
                 '[[muscle]]\nname = "soleus_r"\nshares = [0.8, 0.2]\naliases = ["soleus140_r"]\n'
                 '[[muscle]]\nname = "tibant_r"\nlabel = "df"\nfibre = "mixed"\n')
    s = muscle_set(f)
    assert s.name == "mine" and [m.name for m in s.muscles] == ["soleus_r", "tibant_r"]
    units = {u.name: u for u in problem_units((SLOW, FAST), 1.0, None, s)}
    assert set(units) == {"soleus_pf1", "soleus_pf2", "df"}
    assert units["soleus_pf1"].mtu.F0 == pytest.approx(0.8 * reference_unit("soleus_r").F0)
    assert s.model_name("soleus_r", {"soleus140_r", "tibant_r"}) == "soleus140_r"
    m = build_model("slow-fast", "act", nodes=4, settings=replace(DEFAULT_SETTINGS, muscles=s))
    assert list(m.UNITS) == ["soleus_pf1", "soleus_pf2", "df"]
    assert "knee" not in {j for p, j in m.PJ}  # the soleus does not cross the knee
    assert build_model("slow-fast", "act", nodes=4).structure_spec != m.structure_spec


@pytest.mark.parametrize("text, says", [
    ('[[muscle]]\nname = "soleus_rr"\n', "has no muscle 'soleus_rr'"),
    ('[[muscle]]\nname = "soleus_r"\nshares = [0.7, 0.2]\n', "sum to 1"),
    ('[[muscle]]\nname = "tibant_r"\nfibre = "mixed"\n', "no muscle is split"),
    ('[[muscle]]\nname = "soleus_r"\nshare = [0.5, 0.5]\n', "a muscle takes"),
    ('[[muscle]]\nname = "soleus_r"\nlabel = "x"\n[[muscle]]\nname = "gaslat_r"\nlabel = "x"\n', "share a name"),
    ('name = "x"\n', "no [[muscle]] tables"),
])
def test_a_wrong_set_is_refused_with_what_to_change(tmp_path, text, says):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(MuscleSetError, match="bad.toml") as e:
        load_muscle_set(f)
    assert says in str(e.value)


def test_an_unknown_set_name_lists_the_named_ones():
    with pytest.raises(MuscleSetError, match="study, triceps-surae"):
        muscle_set("triceps")
