"""Simulation data: the model, the state and its memory layout, and the records the pair loops read.

Bottom layer, beside schema, references and version: it imports nothing else of warpsph.
"""
