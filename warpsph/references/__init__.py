"""Reference solutions the runs are checked against: the cantilever's thin-plate theory and its 2D finite-element
period, Wagner's rigid wedge.

Bottom layer, beside sim, schema and version: it imports nothing of warpsph.
"""
