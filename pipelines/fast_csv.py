"""Tables of numbers to CSV, byte for byte as pandas writes them, about ten times faster.

`df.to_csv(path, index=False, float_format="%.10g")` formats every value through a Python
lambda of pandas' (`float_format % value`, one call per value); the virtual lab's truth, the
processed trials and the simulations' time series (the batch's cache) are mostly such tables,
and formatting them was a tenth of each stage's CPU.
`write_csv` formats a whole row with one `%` operation instead: the same `%` of the same float
values (np.float64 is a float), so the same text. Processed trials feed the simulation cache keys
byte for byte, so anything this fast path does not copy exactly is handed to pandas: a column
that is not float64 or int64, a missing value, a label that the csv module would quote, an index
or header of several levels, an empty table (tests/test_fast_csv.py compares both on edge cases).
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

#: labels the csv module writes as they are (QUOTE_MINIMAL quotes the delimiter, the quote
#: character, line breaks, and a label that is empty)
_PLAIN_LABEL = re.compile(r'[^,"\r\n]+')


def _fast_text(df: pd.DataFrame, float_format: str) -> str | None:
    """The CSV text pandas would write (index=False, na_rep ''), or None where the fast path
    does not copy it exactly."""
    if (df.shape[0] == 0 or df.shape[1] == 0 or df.columns.nlevels != 1
            or "%" not in float_format):  # a new-style format: pandas calls str.format
        return None
    labels = list(df.columns)
    if not all(isinstance(c, str) and _PLAIN_LABEL.fullmatch(c) for c in labels):
        return None
    formats, columns = [], []
    for _, col in df.items():
        dtype = col.dtype
        if dtype == np.float64:
            values = col.to_numpy()
            if np.isnan(values).any():  # pandas writes '' for a missing value
                return None
            formats.append(float_format)
        elif dtype == np.int64:  # pandas writes str(int): the float format is not used
            values = col.to_numpy()
            formats.append("%d")
        else:
            return None
        columns.append(values.tolist())
    row = ",".join(formats)
    eol = os.linesep  # pandas' default line terminator
    lines = [",".join(labels)]
    lines += [row % values for values in zip(*columns)]
    return eol.join(lines) + eol


def write_csv(df: pd.DataFrame, path: str | os.PathLike, float_format: str) -> None:
    """Write df as `df.to_csv(path, index=False, float_format=float_format)` does, byte for
    byte (through pandas itself where the fast path does not apply)."""
    text = _fast_text(df, float_format)
    if text is None:
        df.to_csv(path, index=False, float_format=float_format)
        return
    Path(path).write_bytes(text.encode("utf-8"))
