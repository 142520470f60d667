"""pipelines.fast_csv writes what pandas' to_csv writes, byte for byte."""
import numpy as np
import pandas as pd
import pytest

from pipelines import fast_csv

EDGES = [0.0, -0.0, 1.0, -1.0, 0.1, 1 / 3, 2 / 3, 1e-300, 5e-324, 2.2250738585072014e-308, 1e300,
         1.7976931348623157e308, np.inf, -np.inf, 123456789.0, 1234567890.0, 12345678901.0,
         0.5e-4, 1e-5, 9.9999999995, 9.99999999949, 1e16, 2.0**53 + 1, -2.5e-7, np.pi, np.e]


def _pandas_bytes(df, tmp_path, fmt):
    p = tmp_path / "pandas.csv"
    df.to_csv(p, index=False, float_format=fmt)
    return p.read_bytes()


def _fast_bytes(df, tmp_path, fmt):
    p = tmp_path / "fast.csv"
    fast_csv.write_csv(df, p, fmt)
    return p.read_bytes()


@pytest.mark.parametrize("fmt", ["%.10g", "%.4f", "%.6g", "%g", "%.17g", "%.3e"])
def test_same_bytes_as_pandas_on_random_and_edge_values(tmp_path, fmt):
    rng = np.random.default_rng(12)
    n = 300
    cols = {"time_s": np.arange(n) / 100.0,
            "wide": rng.standard_normal(n) * 10.0 ** rng.integers(-12, 12, n),
            "edges": np.resize(np.array(EDGES), n),
            "count": np.arange(n, dtype=np.int64) - 7,
            "tiny": rng.standard_normal(n) * 1e-310}
    df = pd.DataFrame(cols)
    assert fast_csv._fast_text(df, fmt) is not None  # the fast path is the one compared
    assert _fast_bytes(df, tmp_path, fmt) == _pandas_bytes(df, tmp_path, fmt)


def test_same_bytes_as_pandas_on_a_real_trial_shaped_table(tmp_path):
    rng = np.random.default_rng(3)
    df = pd.DataFrame({f"c{j}_rad": rng.standard_normal(51) * 10.0 ** (j % 7 - 3) for j in range(48)})
    assert _fast_bytes(df, tmp_path, "%.10g") == _pandas_bytes(df, tmp_path, "%.10g")


@pytest.mark.parametrize("df", [
    pd.DataFrame({"a": [1.0, np.nan, 3.0]}),                       # missing value: written as ''
    pd.DataFrame({"a": [1.0, 2.0], "b": ["x", "y,z"]}),           # text, quoted by the csv module
    pd.DataFrame({"a,b": [1.0, 2.0]}),                             # a label the csv module quotes
    pd.DataFrame({"a": [True, False]}),                            # bool
    pd.DataFrame({"a": np.array([1.5, 2.5], dtype=np.float32)}),  # float32 (pandas keeps it)
    pd.DataFrame({"a": pd.array([1, None], dtype="Int64")}),       # nullable integers
    pd.DataFrame({0: [1.0, 2.0]}),                                 # a label that is not text
    pd.DataFrame({"a": []}, dtype=float),                          # no rows
    pd.DataFrame(np.ones((2, 2)), columns=pd.MultiIndex.from_tuples([("a", "b"), ("a", "c")])),
])
def test_what_the_fast_path_does_not_copy_goes_through_pandas(tmp_path, df):
    assert fast_csv._fast_text(df, "%.10g") is None
    assert _fast_bytes(df, tmp_path, "%.10g") == _pandas_bytes(df, tmp_path, "%.10g")


def test_new_style_format_goes_through_pandas(tmp_path):
    df = pd.DataFrame({"a": [1.0, 2.5]})
    assert fast_csv._fast_text(df, "{:.3f}") is None
    assert _fast_bytes(df, tmp_path, "{:.3f}") == _pandas_bytes(df, tmp_path, "{:.3f}")
