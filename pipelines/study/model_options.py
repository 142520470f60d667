"""The options of the model every stage that simulates takes (`python -m pipelines.reproduce`,
`pipelines.study`, `pipelines.simulate`, `pipelines.robustness`), declared once: `add_model_options`
adds them to a stage's parser, `settings_from` turns them into the model's settings
(model.defaults.ModelSettings)."""
from __future__ import annotations

import argparse
from dataclasses import replace

from model.defaults import DEFAULT_SETTINGS, MUSCLE_SETS, ModelSettings, muscle_set


def add_model_options(ap: argparse.ArgumentParser) -> None:
    """--muscles: a named muscle set or a .toml file of one's own (model.muscle_sets)."""
    ap.add_argument("--muscles", default="study", metavar="SET",
                    help=f"muscle set: {', '.join(MUSCLE_SETS)} or a .toml file of your own "
                         "(default: study; model/muscle_sets.py)")


def settings_from(args: argparse.Namespace) -> ModelSettings:
    """The model's settings the options ask for: the defaults with the chosen muscle set. Raises
    model.muscle_sets.MuscleSetError (naming the set or file and what to do) for a bad one."""
    return replace(DEFAULT_SETTINGS, muscles=muscle_set(args.muscles))
