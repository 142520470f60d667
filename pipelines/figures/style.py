"""Shared figure style: one theme and one colour per fibre type in every figure, and atomic
PNG/PDF/CSV output. Statistical figures (bars with error bars over cyclists: `grouped_bars`)
and line figures are drawn with matplotlib alone."""
from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display on the lab machines or CI
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipelines.runtime.atomic import write_atomic  # noqa: E402

#: Fibre colour code used by every figure (colour-blind-safe Okabe-Ito hues).
FIBRE_COLOURS = {"slow": "#D55E00", "mixed": "#009E73", "fast": "#0072B2"}
FALLBACK_COLOUR = "#555555"
#: Fibre-combination colours for figures that compare the combinations as wholes (Figure 7):
#: the mixed-mixed combination keeps the mixed fibre's colour; slow-fast, which is neither fibre,
#: takes the remaining Okabe-Ito hue.
COMBINATION_COLOURS = {"slow-fast": "#CC79A7", "mixed-mixed": FIBRE_COLOURS["mixed"]}
#: The one theme of every figure: matplotlib's own style sheets of seaborn's white grid, paper
#: context and deep colours (C0, C1, ... of the line figures), their type THEME_FONT_SCALE
#: larger, the grid lighter, legends framed and no top or right spine (each figure names its
#: fibre colours from the codes above). Matplotlib's sheets, not seaborn itself: importing seaborn loads SciPy's
#: statistics, about 1.1 s of CPU in every process that draws.
THEME_STYLES = ("seaborn-v0_8-whitegrid", "seaborn-v0_8-paper", "seaborn-v0_8-deep")
THEME_FONT_SCALE = 1.1
THEME_RC = {"grid.alpha": 0.4, "axes.spines.top": False, "axes.spines.right": False, "legend.frameon": True}
FONT_SIZES = ("font.size", "axes.labelsize", "axes.titlesize", "xtick.labelsize", "ytick.labelsize",
              "legend.fontsize")


def theme() -> dict:
    """The rcParams of the theme (THEME_STYLES, THEME_FONT_SCALE, THEME_RC)."""
    from matplotlib import font_manager, style
    rc: dict = {}
    for name in THEME_STYLES:
        rc.update(style.library[name])
    for key in FONT_SIZES:  # a size in points, or a name ("medium") relative to font.size
        size = rc.get(key, matplotlib.rcParamsDefault[key])
        if not isinstance(size, (int, float)):
            size = font_manager.FontProperties(size=size).get_size_in_points()
        rc[key] = THEME_FONT_SCALE * float(size)
    return rc | THEME_RC


plt.rcParams.update(theme())


def fibre_colour(name: str) -> str:
    return FIBRE_COLOURS.get(name, FALLBACK_COLOUR)


def combination_colour(name: str) -> str:
    return COMBINATION_COLOURS.get(name, FALLBACK_COLOUR)


#: zlib level of the PNGs: 3 instead of Pillow's 6 encodes a 200-dpi figure about a quarter
#: faster (measured: 0.16 -> 0.12 s for Figure 5) for files about 9 % larger; the pixels are the same
PNG_COMPRESS_LEVEL = 3


def _without_placeholder_layout(fig: plt.Figure) -> None:
    """Drop the layout engine that fig.tight_layout() leaves behind. It adjusts nothing
    (matplotlib's PlaceHolderLayoutEngine), but savefig takes any layout engine as a reason to
    draw the whole figure once more before drawing it into the file: a third of each PNG's and
    PDF's CPU, for the same pixels."""
    from matplotlib.layout_engine import PlaceHolderLayoutEngine
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        fig.set_layout_engine(None)


#: what the PNGs carry beside their pixels: nothing that names the machine or the library's
#: version (matplotlib writes "Software: Matplotlib version ..." by default), so the same figure
#: gives the same bytes wherever it is drawn; the PDFs carry no creation date for the same reason
PNG_METADATA = {"Software": None}
PDF_METADATA = {"CreationDate": None}


def _rendered(write) -> bytes:
    buffer = io.BytesIO()
    write(buffer)
    return buffer.getvalue()


def write_if_changed(path: Path, data: bytes) -> Path:
    """Write `data` to `path` (atomically) unless the file holds these bytes already: a figure
    drawn again from the same inputs leaves its files, and a checkout tracking them, untouched."""
    path = Path(path)
    try:
        if path.stat().st_size == len(data) and path.read_bytes() == data:
            return path
    except FileNotFoundError:
        pass
    return write_atomic(path, lambda p: Path(p).write_bytes(data))


def save_figure(fig: plt.Figure, data: pd.DataFrame, out_dir: Path, stem: str) -> list[Path]:
    """Write `stem`.png (200 dpi), `stem`.pdf (vector) and `stem`.csv (the tidy data behind it),
    each byte for byte the same for the same figure (PNG_METADATA, PDF_METADATA), and each only
    where its bytes changed (`write_if_changed`)."""
    out_dir = Path(out_dir)
    _without_placeholder_layout(fig)
    png = {"compress_level": PNG_COMPRESS_LEVEL}
    files = {
        "png": _rendered(lambda f: fig.savefig(f, format="png", dpi=200, pil_kwargs=png, metadata=PNG_METADATA)),
        "pdf": _rendered(lambda f: fig.savefig(f, format="pdf", metadata=PDF_METADATA)),
        "csv": data.to_csv(index=False).encode(),
    }
    plt.close(fig)
    return [write_if_changed(out_dir / f"{stem}.{ext}", content) for ext, content in files.items()]


def grouped_bars(ax, data: pd.DataFrame, x: str, y: str, hue: str, order: list, hue_order: list,
                 palette: dict, capsize: float = 3.0) -> None:
    """Bars of the mean of `y` for each `x` (in `order`), the levels of `hue` side by side (in
    `hue_order`, one BarContainer each, coloured by `palette`), error bars one sample s.d.
    (pandas' std: n - 1) over the rows; caps `capsize` points wide."""
    stats = data.groupby([hue, x])[y].agg(["mean", "std"])
    width = 0.8 / max(len(hue_order), 1)
    for k, level in enumerate(hue_order):
        s = (stats.loc[level] if level in stats.index.get_level_values(0) else stats.iloc[:0]).reindex(order)
        xs = np.arange(len(order)) - 0.4 + width * (k + 0.5)
        ax.bar(xs, s["mean"], width, color=palette[level], label=level)
        ax.errorbar(xs, s["mean"], yerr=s["std"], fmt="none", ecolor="0.26", elinewidth=1, capsize=capsize,
                    capthick=1)
    ax.set_xticks(range(len(order)))
    ax.set_xlim(-0.5, len(order) - 0.5)
    ax.xaxis.grid(False)
