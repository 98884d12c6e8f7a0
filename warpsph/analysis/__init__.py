"""Post-processing of run files and tables; may import runtime and every layer below, never cli.

Reports, stability detectors, sweeps, charts, plots, rendering, export and the wedge summary.
"""
