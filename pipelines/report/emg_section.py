"""The report's section "The measured EMG against the predicted activations": for each trial with
EMG, how its recordings were read and aligned (the checks' values beside their bounds), each EMG
channel's checks and those left out with why, and the comparison of
pipelines.study.emg_comparison, stated as the numbers fall, with no delay and with the
electromechanical delay."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.processing import pipeline_settings
from pipelines.processing.processed import load_trial
from pipelines.study.emg_comparison import (ACTIVE_FLOOR, BURST_THRESHOLD, EMG_DELAY_S, TONIC_FLOOR,
                                            compared_channels)

COSTS = {"meta": "min-metabolic-activation", "act": "min-activation"}


def _deg(x: float) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.0f}"


def _file_names(note: str) -> str:
    """A note with each path shortened to its file's name (the report is read beside any clone)."""
    import re
    return re.sub(r"(?:[\w.-]*/)+([\w.-]+)", r"\1", note)


def _route_lines(meta: dict) -> list[str]:
    c = meta["crank_from_angle"]
    deg = np.degrees
    return [
        f"- Read as the lab wrote it: markers {meta['source'].split(' + ')[0].split('/')[-1]}, ergometer "
        f"{meta['ergometer_file'].split('/')[-1]} (neo's Spike2 reader). What reading them noted and chose:",
        *[f"  - {_file_names(n)}" for n in meta.get("reading_notes", [])],
        "- The crank from the foot alone: the foot's point whose path is most nearly a circle (the "
        f"spindle) circles a {1000 * c['foot_circle_radius_m']:.1f} mm crank to {1000 * c['foot_circle_rms_m']:.1f} mm "
        f"RMS (bound {1000 * pipeline_settings.CRANK_CIRCLE_MAX_RMS_M:g} mm: a rigid shoe keeps it within a millimetre or two; "
        f"and within {100 * pipeline_settings.CRANK_LENGTH_TOLERANCE:.0f} % of the subject file's {1000 * c['crank_length_m']:.1f} mm).",
        f"- The angle channel's zero from the ergometer alone: the crank forces' direction, taken as "
        f"vertical, puts it {deg(c['angle_zero_rad']):.1f} deg past the instrumented crank's top dead centre "
        f"(concentration {c['force_direction_concentration']:.3f}, bound {pipeline_settings.CRANK_FORCE_MIN_CONCENTRATION:g}; "
        "as accurate as the force is vertical where it is large, some degrees); the tangential channel drives "
        f"the crank when {'positive' if c['tangential_sign'] > 0 else 'negative'}, the radial is positive "
        f"{'outward' if c['radial_sign'] > 0 else 'toward the crank centre'}.",
        f"- Alignment: the cadences (below {pipeline_settings.CADENCE_LOWPASS_HZ:g} Hz) correlate best with the ergometer's clock "
        f"{c['cadence_offset_s']:+.3f} s from the markers' (r {c['cadence_r']:.2f}, {c['cadence_margin']:.2f} above any "
        f"other peak a second away; bound {pipeline_settings.CRANK_FIT_MIN_MARGIN:g}); with the zero fixed, the foot's crank angle "
        f"meets the channel's at {c['offset_s']:+.3f} s, to {deg(c['angle_rms_rad']):.1f} deg RMS (bound "
        f"{pipeline_settings.CRANK_ANGLE_MAX_RMS_DEG:g} deg), and the other crank's match lies {c['side_margin_rev']:.2f} "
        f"revolutions further away (bound {pipeline_settings.CRANK_SIDE_MIN_MARGIN_REV:g}): the forces follow the markers' crank. "
        "An error of the offset would move every EMG timing by the crank's angle in that time "
        f"({deg(2 * np.pi * meta['measured_cadence_rpm'] / 60) / 1000:.2f} deg per ms here), while the EMG's "
        "timing against the instrumented crank itself needs no offset (both are on the ergometer's clock).",
        f"- The spindle: with the stated crank length, it lies {1000 * c['fit_rms_m']:.1f} mm (RMS) from its circle "
        f"(bound {1000 * pipeline_settings.CRANK_FIT_MAX_RESIDUAL_M:.0f} mm); crank centre at "
        f"({', '.join(f'{1000 * v:.0f}' for v in c['crank_centre_m'])}) mm in the lab.",
    ]


def _timing_lines(trial, emg: dict, table: pd.DataFrame, envelopes: pd.DataFrame) -> list[str]:
    """Where each compared muscle's measured burst and predicted activation peak against the
    inverse dynamics' ankle torque peak in the muscle's own direction (plantarflexion for the
    plantarflexors' units, dorsiflexion for the dorsiflexor)."""
    g = trial.grid
    torque = g.load_ankle_dorsiflexion_Nm.to_numpy()
    period = float(g.time_s.iloc[-1])
    rows = table[(table.signal == "activation") & table.used]
    out = [f"- One degree of crank angle is {1000 * period / 360:.2f} ms of the simulated cycle. The inverse "
           f"dynamics' ankle torque peaks at {np.degrees(g.crank_angle_rad.iloc[int(np.argmin(torque))]):.0f} deg "
           f"in plantarflexion ({-torque.min():.1f} N m) and at "
           f"{np.degrees(g.crank_angle_rad.iloc[int(np.argmax(torque))]):.0f} deg in dorsiflexion ({torque.max():.1f} N m)."]

    def when(d: float) -> str:
        return f"{abs(d):.0f} deg ({1000 * period * abs(d) / 360:.0f} ms) {'before' if d > 0 else 'after'}"

    for channel in compared_channels(emg):
        mine = rows[rows.channel == channel]
        if not len(mine):
            continue
        flexor = mine.flexes.iloc[0]
        k = int(np.argmin(torque) if flexor == "plantarflexion" else np.argmax(torque))
        angle = float(np.degrees(g.crank_angle_rad.iloc[k]))
        lead = (angle - mine.emg_mean_peak_deg.iloc[0] + 180) % 360 - 180
        pred = ((angle - mine.predicted_peak_deg + 180) % 360 - 180).to_numpy()
        span = when(pred.max()) if np.isclose(pred.min(), pred.max()) else (
            f"{when(pred.max())} to {when(pred.min())}")
        role = {"plantarflexion": "a plantarflexor", "dorsiflexion": "the dorsiflexor"}[flexor]
        floor = float(envelopes[f"{channel}_mean"].min())
        out.append(f"- {channel} ({mine.muscle.iloc[0]}, {role}): its mean envelope peaks at "
                   f"{mine.emg_mean_peak_deg.iloc[0]:.0f} deg, {when(lead)} that {flexor} torque peak; the "
                   f"predicted activations peak {span} it." + (
                       f" Its envelope never falls below {100 * floor:.0f} % of its peak: active throughout "
                       "the cycle, its onset, offset and lag say little." if floor > TONIC_FLOOR else ""))
    return out


def _check_lines(emg: dict) -> list[str]:
    """Every channel's check values (pipelines.processing.emg_checks), and those left out, why."""
    checks = emg.get("checks", {})
    if not checks:
        return []

    def num(x: float, fmt: str) -> str:
        return "-" if x is None or not np.isfinite(x) else format(x, fmt)
    L = ["", "Each channel checked before it is compared (flat, clipped, mains hum, noise floor; "
         "bounds in pipelines/processing/pipeline_settings.py):", "",
         "| channel | distinct values | held at its extremes (%) | band power on mains lines (%) | "
         "envelope loud / quiet | median frequency (Hz) | verdict |", "|---" * 7 + "|"]
    for c, k in checks.items():
        L.append(f"| {c} | {k['levels']} | {num(100 * k['clipped_fraction'], '.2f')} | "
                 f"{num(100 * k['mains_fraction'], '.0f')} | {num(k['modulation'], '.2f')} | "
                 f"{num(k['median_hz'], '.0f')} | {', '.join(k['reasons']) or 'compared'} |")
    L.append("")
    for c, v in emg.get("left_out", {}).items():
        L.append(f"- {c} (on {v['muscle']}) is left out of the comparison: {v.get('why', ', '.join(v['reasons']))}.")
    return L


def _delay_lines(table: pd.DataFrame) -> list[str]:
    """Every measure of the used activations with no delay and with the cited one."""
    rows = table[(table.signal == "activation") & table.used].sort_values(
        ["channel", "muscles", "cost", "fibres", "delay_ms"], kind="stable")
    if not len(rows) or rows.delay_ms.nunique() < 2:
        return []
    deg = rows[rows.delay_ms > 0].delay_deg.iloc[0]
    L = ["", f"With the electromechanical delay: the envelopes shifted {1000 * EMG_DELAY_S:.0f} ms later "
         f"({deg:.0f} deg of crank here), so that they stand where the force they cause would (the "
         "delay from the literature, pipelines/study/emg_comparison.py; nothing fitted to this EMG):", "",
         "| channel | set | cost | fibres | delay (ms) | onset / peak / offset, EMG mean (deg) | "
         "r (mean) | r (cycle) | lag (deg) |", "|---" * 9 + "|"]
    for r in rows.itertuples():
        L.append(f"| {r.channel} | {r.muscles} | {r.cost} | {r.fibres} | {r.delay_ms:.0f} | "
                 f"{_deg(r.emg_mean_onset_deg)} / {_deg(r.emg_mean_peak_deg)} / {_deg(r.emg_mean_offset_deg)} | "
                 f"{r.r_mean:.2f} | {r.r_cycle:.2f} | {r.lag_deg:+.0f} |")
    return L


def emg_section(emg_table: pd.DataFrame, processed: Path, out: Path) -> list[str]:
    """The section (empty when no trial has EMG)."""
    if emg_table is None or not len(emg_table):
        return []
    L = ["## The measured EMG against the predicted activations", "",
         "A real cyclist's surface EMG, recorded beside the motion, held against the activations the "
         "model predicts for the same crank cycle. The EMG: band-pass "
         f"{pipeline_settings.EMG_BAND_HZ[0]:g}-{pipeline_settings.EMG_BAND_HZ[1]:g} Hz, full-wave rectified, {pipeline_settings.EMG_ENVELOPE_HZ:g} Hz "
         "low-pass (the linear envelope; sources in pipelines/processing/pipeline_settings.py), taken over "
         "the trial's whole crank cycles on the markers' clock and divided by the peak of its mean over "
         "them. A prediction: the muscle's units' activations weighted by their F0. Both curves are "
         "compared in shape, each over its own peak: an envelope in volts says nothing of a muscle's "
         f"absolute activation. A burst is where a curve lies above {100 * BURST_THRESHOLD:.0f} % of its range "
         "(onset and offset: the longest such run); r: Pearson's correlation at the simulation's nodes "
         "(with the mean envelope, and with the simulated cycle's); lag: the shift of the prediction "
         "(positive: late) that correlates best with the mean envelope. A channel that carries no muscle's "
         "signal (flat, clipped, mains hum or a noise floor) is left out. Every measure is given as "
         f"recorded and with the envelope {1000 * EMG_DELAY_S:.0f} ms later, the electromechanical delay "
         "from EMG to force that the model's activation dynamics hold only part of. No constant of the "
         "model or the comparison is tuned to the EMG.", ""]
    for trial_name in sorted(set(emg_table.trial)):
        trial = load_trial(Path(processed) / trial_name.split("_")[0] / f"{trial_name}.csv")
        meta, both = trial.meta, emg_table[emg_table.trial == trial_name]
        table = both[both.delay_ms == 0] if "delay_ms" in both else both  # as recorded, no delay
        emg = meta["emg"]
        L += [f"### {trial_name}", ""]
        if "crank_from_angle" in meta:
            L += _route_lines(meta)
        channels = compared_channels(emg)
        L.append(f"- EMG of {len(channels)} muscles ({', '.join(f'{c}: {m}' for c, m in channels.items())}) "
                 f"over {emg['cycles']} whole cycles; the simulation tracks cycle {emg['simulated_cycle']}.")
        L += _check_lines(emg)
        crank_figure = out / "figures" / f"crank_fit_{trial_name}.png"
        if crank_figure.is_file():
            L += ["", f"![The crank fit against the foot markers, {trial_name}](figures/{crank_figure.name})", ""]
        envelopes = pd.read_csv(Path(processed) / trial_name.split("_")[0] / emg["file"])
        L += _timing_lines(trial, emg, table, envelopes)
        unused = table[(table.signal == "activation") & ~table.used]
        for r in unused.itertuples():
            L.append(f"- {r.muscle} is unused by the {r.muscles} set's {COSTS[r.cost]} optimum ({r.fibres}): its "
                     f"activation peaks at {r.peak:.4f} (under {ACTIVE_FLOOR:g}), so its shape is not compared.")
        L += ["", "| channel | muscle | set | cost | fibres | peak activation | onset / peak / offset, predicted (deg) | "
              "onset / peak / offset, EMG mean (deg) | r (mean) | r (cycle) | lag (deg) |", "|---" * 11 + "|"]
        for r in table[(table.signal == "activation") & table.used].itertuples():
            L.append(f"| {r.channel} | {r.muscle} | {r.muscles} | {r.cost} | {r.fibres} | {r.peak:.3f} | "
                     f"{_deg(r.predicted_onset_deg)} / {_deg(r.predicted_peak_deg)} / {_deg(r.predicted_offset_deg)} | "
                     f"{_deg(r.emg_mean_onset_deg)} / {_deg(r.emg_mean_peak_deg)} / {_deg(r.emg_mean_offset_deg)} | "
                     f"{r.r_mean:.2f} | {r.r_cycle:.2f} | {r.lag_deg:+.0f} |")
        exc = table[(table.signal == "excitation") & table.used]
        if len(exc):
            L += ["", "With the excitations (the model's neural input, before its activation dynamics) in place "
                  "of the activations: " + "; ".join(
                      f"{ch} r {g.r_mean.min():.2f} to {g.r_mean.max():.2f}, lag {g.lag_deg.min():+.0f} to "
                      f"{g.lag_deg.max():+.0f} deg" for ch, g in exc.groupby("channel", sort=False)) + "."]
        act = table[(table.signal == "activation") & table.used]

        def summary(ch: str, g: pd.DataFrame) -> str:
            text = f"{ch} ({g.muscle.iloc[0]}) r {g.r_mean.min():.2f} to {g.r_mean.max():.2f}"
            if envelopes[f"{ch}_mean"].min() > TONIC_FLOOR:  # no burst to time
                return text + ", its EMG active throughout"
            return (text + f", the prediction {'late' if g.lag_deg.median() > 0 else 'early'} by "
                    f"{abs(g.lag_deg).min():.0f} to {abs(g.lag_deg).max():.0f} deg")
        L += ["", "In short: " + "; ".join(summary(ch, g) for ch, g in act.groupby("channel", sort=False)) + "."]
        L += _delay_lines(both)
        figure = out / "figures" / f"emg_{trial_name}.png"
        if figure.is_file():
            L += ["", f"![EMG against the predictions, {trial_name}](figures/{figure.name})"]
        L.append("")
    return L
