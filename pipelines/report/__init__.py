"""paper/REPORT.md from the study's results."""
