"""Every figure of the reproduction, in one style (style.py)."""
