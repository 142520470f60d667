"""How the work runs: the batch's executor (Dask), per-stage caches, atomic writes, the set-up check."""
