"""Figure of one virtual cyclist's six conditions: joint angles (the lab's truth), pedal-force
components and crank torque (from the recorded C3D files, with the crank angle from the
markers), each averaged over the trial's whole cycles against crank angle."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.recordings.crank import fit_crank_circle
from pipelines.recordings.markersets import MarkerSet, load_marker_set
from pipelines.figures.style import plt, save_figure
from pipelines.recordings import read_recording, validate
from pipelines.recordings.subject import read_subject

BIN_DEG = 5.0


def _cycle_mean(theta: np.ndarray, values: dict[str, np.ndarray]) -> pd.DataFrame:
    """Mean over the whole cycles of each series, interpolated to a crank-angle grid of BIN_DEG."""
    grid = np.arange(0.0, 360.0, BIN_DEG)
    k = np.floor(theta / (2 * np.pi))
    out = {"crank_angle_deg": grid}
    for name, v in values.items():
        cycles = []
        for c in np.unique(k)[1:-1]:  # the partial first and last cycles are dropped
            sel = (k >= c - 1) & (k <= c + 1)  # neighbours give the interpolation its ends
            cycles.append(np.interp(np.radians(grid) + 2 * np.pi * c, theta[sel], v[sel]))
        out[name] = np.mean(cycles, axis=0)
    return pd.DataFrame(out)


def recorded_crank_quantities(path: Path, marker_set: MarkerSet, crank_length: float) -> tuple[np.ndarray, dict]:
    rec = validate(read_recording(path), marker_set.spindle, ["R_PEDAL_NORMAL", "R_PEDAL_RADIAL"])
    spindle = np.mean([rec.marker(m) for m in marker_set.spindle], axis=0)
    ok = np.all(np.isfinite(spindle), axis=1)
    circle = fit_crank_circle(spindle)
    theta = np.interp(rec.analog_time, rec.marker_time[ok], circle.angle(spindle[ok]))
    fn = rec.analog("R_PEDAL_NORMAL")
    return theta, {"force_normal_N": fn, "force_radial_N": rec.analog("R_PEDAL_RADIAL"),
                   "right_crank_torque_Nm": crank_length * fn}


def lab_figures(raw: Path, truth: Path, out_dir: Path) -> list[Path]:
    """The virtual lab's two figures: one cyclist's recordings against its truth
    (`virtual_lab_figure`) and the lab against the real recordings (`lab_vs_real_figure`)."""
    return virtual_lab_figure(raw, truth, out_dir) + lab_vs_real_figure(truth, out_dir)


def virtual_lab_figure(raw: Path, truth: Path, out_dir: Path, cyclist: str = "C01") -> list[Path]:
    subject = read_subject(raw / cyclist / f"{cyclist}_subject.json")
    marker_set = load_marker_set()
    rows = []
    for trial in subject.pedalling:
        cond = trial.condition
        tr = pd.read_csv(truth / cyclist / f"{cyclist}_{cond.label}.csv")
        angles = _cycle_mean(tr.crank_angle_rad.to_numpy(), {
            "knee_angle_deg": 180.0 - np.degrees(tr.knee_flexion_rad.to_numpy()),
            "ankle_angle_deg": 90.0 - np.degrees(tr.ankle_dorsiflexion_rad.to_numpy())})
        theta, rec = recorded_crank_quantities(subject.trial_path(trial), marker_set,
                                               subject.crank_length)
        forces = _cycle_mean(theta, rec)
        d = angles.merge(forces, on="crank_angle_deg")
        d.insert(0, "condition", cond.label)
        d.insert(0, "cyclist", cyclist)
        rows.append(d)
    data = pd.concat(rows, ignore_index=True)
    panels = [("knee_angle_deg", "knee angle (deg; 180 = straight)"),
              ("ankle_angle_deg", "ankle angle (deg; 90 = neutral, > 90 plantarflexed)"),
              ("force_normal_N", "pedal force normal to crank (N)"),
              ("force_radial_N", "pedal force along crank, outwards (N)"),
              ("right_crank_torque_Nm", "right-crank torque (N m)")]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 12), sharex=True)
    colours = plt.cm.viridis(np.linspace(0, 0.9, data.condition.nunique()))
    for ax, (col, label) in zip(axes, panels):
        for colour, (cond, g) in zip(colours, data.groupby("condition", sort=False)):
            ax.plot(g.crank_angle_deg, g[col], color=colour, lw=1.6,
                    ls="--" if cond.startswith("60rpm_44") else "-", label=cond.replace("_", " / "))
        ax.set_ylabel(label, fontsize=8)
        if not col.endswith("_deg"):
            ax.axhline(0, color="0.8", lw=0.6)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3, frameon=False)
    axes[-1].set_xlabel("crank angle (deg; 0 = top dead centre)")
    axes[-1].set_xticks(np.arange(0, 361, 45))
    fig.suptitle(f"Virtual lab, cyclist {cyclist}: angles (truth), forces and torque (recorded)",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, data, out_dir, "virtual_lab")


#: (coordinate, axis label) of the lab-versus-recording figure; angles in the project's (and
#: OpenSim's) convention: flexion and dorsiflexion positive, hip = thigh from vertical
COMPARED = (("knee_flexion", "knee flexion (deg)"),
            ("ankle_dorsiflexion", "ankle dorsiflexion (deg)"),
            ("hip_flexion", "hip flexion: thigh from vertical (deg)"))


def lab_vs_real_figure(truth: Path, out_dir: Path, condition: str = "120rpm_13Nm",
                       recording: Path | None = None) -> list[Path]:
    """The lab's joint angles (each cyclist's truth, mean over the trial's whole cycles) beside the
    real seated recording's steady cycles (mean +/- s.d.) and the published ranges of submaximal
    seated cycling (settings.ERICSON_1988_DEG, YUM_2021_RANGE_DEG), against crank angle."""
    from pipelines.virtual_lab import world
    from pipelines.virtual_lab.measured import (COMPARISON_GRID, lab_curves, recording_curves,
                                                recording_spread, shape_correlation, steady_cycles)
    cycles = steady_cycles(recording)
    real, spread = recording_curves(cycles), recording_spread(cycles)
    lab = {p.parent.name: lab_curves(pd.read_csv(p))
           for p in sorted(Path(truth).glob(f"*/*_{condition}.csv"))}
    if not lab:
        raise FileNotFoundError(f"{truth}: no truth files for {condition}; run python -m pipelines.virtual_lab")
    deg = np.degrees(COMPARISON_GRID)
    rows = [pd.DataFrame({"source": "recording", "crank_angle_deg": deg,
                          **{f"{n}_deg": np.degrees(real[n]) for n, _ in COMPARED},
                          **{f"{n}_sd_deg": np.degrees(spread[n]) for n, _ in COMPARED}})]
    rows += [pd.DataFrame({"source": cid, "crank_angle_deg": deg,
                           **{f"{n}_deg": np.degrees(c[n]) for n, _ in COMPARED}}) for cid, c in lab.items()]
    data = pd.concat(rows, ignore_index=True)
    fig, axes = plt.subplots(len(COMPARED), 1, figsize=(7.5, 10), sharex=True)
    colours = plt.cm.viridis(np.linspace(0.15, 0.85, len(lab)))
    rpm = np.mean(cycles.cadence_rpm)
    for ax, (name, label) in zip(axes, COMPARED):
        r_deg, s_deg = np.degrees(real[name]), np.degrees(spread[name])
        ax.fill_between(deg, r_deg - s_deg, r_deg + s_deg, color="0.8", lw=0)
        ax.plot(deg, r_deg, color="k", lw=1.8,
                label=f"real seated sprint, {len(cycles.cadence_rpm)} cycles at {rpm:.0f} rpm (mean, s.d.)")
        for colour, (cid, c) in zip(colours, lab.items()):
            r = shape_correlation(c[name], real[name])
            ax.plot(deg, np.degrees(c[name]), color=colour, lw=1.4,
                    label=f"lab {cid}, {condition.replace('_', ' / ')} (r = {r:.3f})")
        lo, hi = world.ERICSON_1988_DEG[name]
        ax.axhspan(lo, hi, color="tab:orange", alpha=0.12, lw=0)
        ax.axhline(lo, color="tab:orange", lw=0.8, ls="--")
        ax.axhline(hi, color="tab:orange", lw=0.8, ls="--", label=f"Ericson et al. 1988: {lo:g} to {hi:g}")
        # Yum et al. give a range only: a bar of that length about the lab's mid-range
        mid = np.mean([0.5 * (np.degrees(c[name]).max() + np.degrees(c[name]).min()) for c in lab.values()])
        yum = world.YUM_2021_RANGE_DEG[name]
        ax.errorbar([366], [mid], yerr=[[yum / 2], [yum / 2]], color="tab:red", capsize=4, lw=2,
                    label=f"Yum et al. 2021: range {yum:g} (about the lab's mid-range)")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, frameon=False, loc="best")
    axes[-1].set_xlabel("crank angle (deg; 0 = top dead centre)")
    axes[-1].set_xticks(np.arange(0, 361, 45))
    axes[-1].set_xlim(0, 372)
    fig.suptitle("Virtual lab vs the real seated recording (shape) and published submaximal ranges\n"
                 "r: correlation of the lab's curve with the recording's over the cycle", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, data, out_dir, "virtual_lab_vs_real")
