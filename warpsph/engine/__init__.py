"""The pair-loop engine; may import schemes, physics, sim and the bottom layer, never solver or above.

Neighbour list, loop builds (lanes, launches), the renormalisation and rates passes, ghost walls and the
time integration.
"""
