"""Running a case; may import scenes, solver and the layers below, never analysis or cli.

Case files and their checks, the runner, checkpoints, the health guard, interrupts, probes and run files.
"""
