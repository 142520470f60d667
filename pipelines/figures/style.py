"""Shared figure style: one seaborn theme and one colour per fibre type in every figure, and
atomic PNG/PDF/CSV output. Statistical figures (bars with error bars over cyclists) use seaborn;
line figures use matplotlib under the same theme."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display on the lab machines or CI
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402
import seaborn as sns  # noqa: E402

from pipelines.runtime.atomic import write_atomic  # noqa: E402

#: Fibre colour code used by every figure (colour-blind-safe Okabe-Ito hues).
FIBRE_COLOURS = {"slow": "#D55E00", "mixed": "#009E73", "fast": "#0072B2"}
FALLBACK_COLOUR = "#555555"
#: Fibre-combination colours for figures that compare the combinations as wholes (Figure 7):
#: the mixed-mixed combination keeps the mixed fibre's colour; slow-fast, which is neither fibre,
#: takes the remaining Okabe-Ito hue.
COMBINATION_COLOURS = {"slow-fast": "#CC79A7", "mixed-mixed": FIBRE_COLOURS["mixed"]}
#: The one theme of every figure: white grid, paper-sized type, no colour cycle of its own (each
#: figure names its colours from the codes above).
THEME = {"style": "whitegrid", "context": "paper", "font_scale": 1.1,
         "rc": {"grid.alpha": 0.4, "axes.spines.top": False, "axes.spines.right": False}}
sns.set_theme(**THEME)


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


def save_figure(fig: plt.Figure, data: pd.DataFrame, out_dir: Path, stem: str) -> list[Path]:
    """Write `stem`.png (200 dpi), `stem`.pdf (vector) and `stem`.csv (the tidy data behind it)."""
    out_dir = Path(out_dir)
    _without_placeholder_layout(fig)
    png = {"compress_level": PNG_COMPRESS_LEVEL}
    paths = [
        write_atomic(out_dir / f"{stem}.png", lambda p: fig.savefig(p, format="png", dpi=200, pil_kwargs=png)),
        # no creation date: the same figure gives the same bytes on every run, as the PNG does
        write_atomic(out_dir / f"{stem}.pdf", lambda p: fig.savefig(p, format="pdf", metadata={"CreationDate": None})),
        write_atomic(out_dir / f"{stem}.csv", lambda p: data.to_csv(p, index=False)),
    ]
    plt.close(fig)
    return paths
