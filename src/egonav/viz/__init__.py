"""Figures: top-down scene and trajectory plots, per-step debug panels (matplotlib, the ``viz`` extra)."""
