"""The predicted activations held against a cyclist's measured EMG: for every processed trial with
EMG envelopes (pipelines.processing.emg.cycle_envelopes; the trial's metadata maps each channel to
the model's muscle it is on), every simulation of it and every channel whose muscle the
simulation models, the timing and shape of the predicted activation against the envelope over the
crank cycle.

A muscle's predicted activation is its units' activations weighted by their F0 (the study's two
fibre-type units of gasmed_r, the triceps surae's three muscles of two units each; tibant_r is one
unit): the activation of the whole muscle's force capacity. The same is done for the excitation
(the model's neural input, which surface EMG measures more directly than the activation that the
activation dynamics make of it): `signal` says which. Both curves are compared in shape
only: each is divided by its own peak (an EMG envelope in volts, normalised within the trial,
says nothing of the muscle's absolute activation). Measures, all over the simulated cycle
(crank angle from top dead centre, degrees at this edge):
- onset, peak and offset: the main burst is the longest run of the cycle (wrapping at top dead
  centre) where the curve lies above BURST_THRESHOLD of its range (minimum to peak);
- r: Pearson's correlation of the two curves at the simulation's nodes, with the EMG of the
  simulated cycle (`r_cycle`) and with its mean over the trial's whole cycles (`r_mean`);
- lag: the shift of the prediction (degrees, positive: the prediction is late) that maximises the
  circular cross-correlation with the mean envelope (Hug & Dorel 2009 review its use for pedalling).
A muscle the optimum leaves unused (peak under ACTIVE_FLOOR) is marked `used` False: its measures
are kept in the table, and the report and figure say it is unused instead of comparing its shape.
A channel the processing found to carry no muscle's signal (pipelines.processing.emg_checks: the
trial's metadata lists it under the EMG's `left_out`) is not compared at all.

The electromechanical delay. Surface EMG leads the force it causes by a delay of tens of
milliseconds (EMG_DELAY_S), of which the model's first-order activation dynamics (time constants
25-45 ms) hold only a part: with its rigid tendon the model's force follows its activation at
once. So every measure is given twice (`delay_ms`): with no delay, and with the measured envelope
shifted later by the cited delay, circularly over the cycle, in crank degrees from the simulated
cycle's duration (`delay_deg`), so that it stands where the force it causes would. The delay
enters the comparison, not the model: the model is the study's, and its activation dynamics are
its own account of the time from excitation to force, which a delay added to it would count
twice over. For the excitations, whose activation dynamics still lie between them and the force,
the shift over-corrects by about those dynamics' lag. The delay is the literature's; nothing is
fitted to this cyclist's EMG: no constant of the model or of this comparison is tuned to it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.processing.processed import trial_metas

#: a burst is where a curve lies above this fraction of its range (minimum to peak): our choice
#: (Hug & Dorel 2009, J Electromyogr Kinesiol 19:182, review the onset thresholds pedalling studies
#: use; the value is not taken from them), over the range rather than the peak so that a tonic
#: floor (an envelope that never falls near zero) is not read as activity
BURST_THRESHOLD = 0.20
#: a muscle whose predicted peak stays below this activation (or excitation) is reported as unused,
#: not compared in shape: a curve that never leaves the lower bounds' neighbourhood is the
#: optimum's numerical noise, and dividing it by its own peak would magnify that noise into a burst
ACTIVE_FLOOR = 0.01
#: an envelope whose mean never falls below this fraction of its peak is reported as active
#: throughout the cycle: its burst's onset, offset and lag are then weakly defined
TONIC_FLOOR = 0.5
#: the electromechanical delay, s, from the surface EMG to the force it causes: Cavanagh & Komi
#: (1979, Eur J Appl Physiol 42:159) measured about 50 ms in voluntary elbow flexions (mean values
#: of 50-56 ms over their contraction types), Begovic et al. (2014, Front Physiol 5:494) 49.7 ms in
#: the quadriceps; Zhou et al. (1995, J Hum Mov Stud 28:127) found 20-100 ms over 176 people's knee
#: extensors, the literature's range (Hug & Dorel 2009, J Electromyogr Kinesiol 19:182, discuss it
#: for pedalling): the value is its typical one, not a measurement on this cyclist
EMG_DELAY_S = 0.050
#: the delays every measure is given for, s: none (the EMG as recorded) and the cited one
DELAYS_S = (0.0, EMG_DELAY_S)
#: the EMG comparison's table (paper/results/emg_comparison.csv)
COMPARISON_FILE = "emg_comparison.csv"


SIGNALS = ("activation", "excitation")


def muscle_activation(series: pd.DataFrame, units: list[dict], muscle: str,
                      signal: str = "activation") -> np.ndarray | None:
    """The F0-weighted activation (or excitation) of `muscle`'s units (a simulation's result row's
    `muscle_units`: unit, muscle, F0_n) from its series; None if the simulation does not model it."""
    mine = [u for u in units if u["muscle"] == muscle]
    if not mine:
        return None
    f0 = np.array([u["F0_n"] for u in mine], float)
    a = np.stack([series[f"{u['unit']}_{signal}"].to_numpy() for u in mine], axis=1)
    return a @ f0 / f0.sum()


def flexes(units: list[dict], muscle: str) -> str:
    """The ankle action of a modelled muscle: its units sit in the plantarflexor's slots (pf1,
    pf2) or are the dorsiflexor (no slot)."""
    slots = {u["slot"] for u in units if u["muscle"] == muscle}
    return "dorsiflexion" if slots == {None} else "plantarflexion"


def burst(angle_deg: np.ndarray, x: np.ndarray, threshold: float = BURST_THRESHOLD) -> dict[str, float]:
    """Onset, peak and offset crank angles (deg) of the main burst of `x` over one cycle sampled
    at `angle_deg` (first and last points the same instant, top dead centre); NaN onset and offset
    when the curve never falls below the threshold (active throughout)."""
    a, v = np.asarray(angle_deg, float)[:-1], np.asarray(x, float)[:-1]
    peak = float(a[int(np.argmax(v))])
    level = v.min() + threshold * (v.max() - v.min())
    on = v > level
    if on.all() or not on.any():
        return {"onset_deg": float("nan"), "peak_deg": peak, "offset_deg": float("nan")}
    start = int(np.flatnonzero(~on)[0])  # begin from an inactive sample: bursts never wrap then
    rolled = np.roll(on, -start)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rolled.astype(int), [0]])))
    runs = list(zip(edges[::2], edges[1::2]))
    s, e = max(runs, key=lambda r: r[1] - r[0])
    n = len(a)
    return {"onset_deg": float(a[(s + start) % n]), "peak_deg": peak, "offset_deg": float(a[(e - 1 + start) % n])}


def circular_lag(x: np.ndarray, y: np.ndarray, step_deg: float) -> float:
    """The shift of `x` (deg, positive: x is late) that best correlates it with `y` over a cycle
    (both sampled at equal steps of `step_deg`, last point excluded)."""
    x, y = x - x.mean(), y - y.mean()
    c = [np.dot(np.roll(x, -k), y) for k in range(len(x))]
    k = int(np.argmax(c))
    return float((k if k <= len(x) // 2 else k - len(x)) * step_deg)


def delayed(x: np.ndarray, fraction: float) -> np.ndarray:
    """A cycle's curve `x` (equal steps, first and last points the same instant) shifted later by
    `fraction` of the cycle, circularly (linear interpolation); `x` itself for no shift."""
    x = np.asarray(x, float)
    if fraction == 0:
        return x
    n = len(x) - 1
    u = np.arange(n + 1) / n
    y = np.interp((u[:-1] - fraction) % 1.0, u, np.append(x[:-1], x[0]))
    return np.append(y, y[0])


def compared_channels(emg: dict) -> dict[str, str]:
    """A trial's EMG channels that are compared (channel -> the model's muscle): those its
    metadata maps to a muscle, without any the processing left out."""
    return {c: m for c, m in emg.get("muscles", {}).items() if c not in emg.get("left_out", {})}


#: deg of crank from top dead centre: the cycle's fourth quadrant, the late upstroke (pedalling
#: EMG is commonly described by the crank's quadrants; Hug & Dorel 2009), where the knee flexes
#: toward top dead centre
LATE_UPSTROKE_DEG = (270.0, 360.0)


def quadrant_share(angle_deg: np.ndarray, x: np.ndarray, window: tuple[float, float] = LATE_UPSTROKE_DEG) -> float:
    """The share of a curve's area above its minimum that lies in a crank-angle window (deg, of one
    cycle from top dead centre; equal steps, last point the first's instant): 0.25 for a flat
    curve's noise spread evenly, near 1 for a burst inside the window."""
    a, v = np.asarray(angle_deg, float)[:-1] % 360.0, np.asarray(x, float)[:-1]
    v = v - v.min()
    total = v.sum()
    return float(v[(a >= window[0]) & (a < window[1])].sum() / total) if total > 0 else float("nan")


def _measures(prefix: str, angle: np.ndarray, x: np.ndarray) -> dict:
    return {**{f"{prefix}_{k}": v for k, v in burst(angle, x).items()},
            f"{prefix}_late_upstroke_share": quadrant_share(angle, x)}


def compare_curves(u: np.ndarray, angle: np.ndarray, s: np.ndarray, a: np.ndarray,
                   cycle: np.ndarray, mean: np.ndarray) -> dict:
    """The measures of a prediction `a` at the simulation's cycle fractions `s` against an
    envelope's simulated cycle `cycle` and mean `mean` at the EMG's cycle fractions `u` (crank
    angle `angle`, deg)."""
    measured = {"cycle": np.interp(s, u, cycle), "mean": np.interp(s, u, mean)}
    pred = np.interp(u, s, a)  # at the EMG's instants, for timing and lag
    step = 360.0 * (u[1] - u[0])
    return {"r_cycle": float(np.corrcoef(a, measured["cycle"])[0, 1]),
            "r_mean": float(np.corrcoef(a, measured["mean"])[0, 1]),
            "lag_deg": circular_lag(pred[:-1], mean[:-1], step),
            **_measures("predicted", angle, pred), **_measures("emg_cycle", angle, cycle),
            **_measures("emg_mean", angle, mean)}


def emg_comparison(sims: pd.DataFrame, rows: dict[str, dict], processed: Path,
                   delays_s: tuple[float, ...] = DELAYS_S) -> pd.DataFrame:
    """One row per (trial with EMG, optimal simulation, compared channel whose muscle it models,
    signal: activation or excitation, delay: each of `delays_s`); empty when no processed trial
    has EMG."""
    out = []
    for csv, meta in trial_metas(processed):
        emg = meta.get("emg")
        if not emg or not emg.get("file") or not compared_channels(emg):
            continue
        table = pd.read_csv(csv.parent / emg["file"])
        u = table.cycle_fraction.to_numpy()
        angle = np.degrees(table.crank_angle_rad.to_numpy())
        period = float(table.time_s.iloc[-1])  # the simulated cycle's duration
        for _, sim in sims[(sims.trial == csv.stem) & (sims.status == "optimal")].iterrows():
            row = rows.get(sim.sim_id)
            if row is None or not row.get("series_file"):
                continue
            series = pd.read_csv(row["series_file"])
            t = series.time_s.to_numpy()
            s = t / t[-1]
            for (channel, muscle), signal in ((cm, sg) for cm in compared_channels(emg).items() for sg in SIGNALS):
                a = muscle_activation(series, row.get("muscle_units", []), muscle, signal)
                if a is None:
                    continue
                for delay in delays_s:
                    shift = delay / period
                    out.append({"trial": csv.stem, "cyclist": meta["subject"], "sim_id": sim.sim_id,
                                "muscles": sim.muscles, "fibres": sim.fibres, "cost": sim.cost,
                                "channel": channel, "muscle": muscle, "signal": signal,
                                "flexes": flexes(row.get("muscle_units", []), muscle),
                                "peak": float(a.max()), "mean": float(a.mean()), "used": bool(a.max() >= ACTIVE_FLOOR),
                                **compare_curves(u, angle, s, a, delayed(table[f"{channel}_cycle"].to_numpy(), shift),
                                                 delayed(table[f"{channel}_mean"].to_numpy(), shift)),
                                "emg_cycles": emg["cycles"], "delay_ms": 1000.0 * delay, "delay_deg": 360.0 * shift})
    return pd.DataFrame(out)
