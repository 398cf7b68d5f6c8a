"""Figures, one module per figure family; each `plot_*` returns a matplotlib Figure.

Saving (PNG + PDF) lives in `budmap.plots.common.save`; scripts call it, the plot functions never
touch the file system, so tests can draw them from synthetic frames.
"""
