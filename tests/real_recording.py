"""Copies of the real seated sprint in reference_data/ (never the files themselves), cut to a
time window, for the tests of the OpenSim route and of its plausibility checks."""
from __future__ import annotations

import shutil
from pathlib import Path


from pipelines.recordings.opensim_files import read_storage, write_storage
from pipelines.recordings.reference_data import real_cyclist_dir

REAL = real_cyclist_dir()
IK, LOADS, MODEL = "s01c0101_inverseKinematics.mot", "s01c0101_externalLoads.mot", "s01_modelScaled.osim"
#: a few steady cycles of the sprint (about 120 rpm there): keeps the tests short
WINDOW_S = (3.0, 5.2)


def cut(src: Path, dst: Path, window=WINDOW_S) -> None:
    """A storage file restricted to a time window, header kept."""
    lines = src.read_text().splitlines()
    end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    keep = [ln for ln in lines[end + 2:] if ln.strip() and window[0] <= float(ln.split()[0]) <= window[1]]
    dst.write_text("\n".join(lines[:end + 2] + keep) + "\n")


def copy_real_recording(tmp: Path, window=WINDOW_S) -> Path:
    """tmp/W01: the real cyclist's subject file, model and the two .mot files cut to `window`."""
    d = tmp / "W01"
    d.mkdir(parents=True)
    cut(REAL / IK, d / IK, window)
    cut(REAL / LOADS, d / LOADS, window)
    shutil.copy(REAL / MODEL, d / MODEL)
    shutil.copy(REAL / "W01_subject.json", d / "W01_subject.json")
    return d


def edit_storage(path: Path, edit) -> None:
    """Rewrite a storage file with edit(labels, data) applied to its columns (in place)."""
    st = read_storage(path)
    data = st.data.copy()
    edit(st.labels, data)
    write_storage(path, st.labels, st.time, data, in_degrees=bool(st.in_degrees))
