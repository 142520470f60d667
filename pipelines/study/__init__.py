"""The study: one simulation, the batch, the scaling rule, statistics, findings, robustness."""
