"""Scenes: from a validated case to particles, boundaries and probes (`Scene`).

A scene states only what its physics needs: the beam creates no fluid, and with the default particle
clamp no ghosts either; the wedge models half the symmetric scene behind a mirror and only the water
its probes can hear. Each scene type (`SceneType`) carries its case schema, its consistency check and
its builder; `SCENES` is the registry the case validation reads.
"""

from __future__ import annotations

from warpsph.scenes.base import Scene, SceneType
from warpsph.scenes.beam import BEAM_FORMULAS, beam_acoustic, beam_check, beam_schema, build_beam
from warpsph.scenes.rings import build_rings, rings_check, rings_schema
from warpsph.scenes.wedge import WEDGE
from warpsph.sim.layout import morton_order

__all__ = ["SCENES", "Scene", "SceneType", "build_scene"]

#: the beam defaults to the accurate formulation with the ghost clamp; the rings and the wedge to the paper's,
#: since the quadratic fit was measured unstable on both impacts (docs/results.md, 'Accurate formulation')
SCENES = {"beam": SceneType(beam_schema(), beam_check, build_beam, beam_acoustic, BEAM_FORMULAS, "accurate",
                            {"accurate": {"geometry.clamp": "ghosts"}, "paper": {"geometry.clamp": "particles"}}),
          "rings": SceneType(rings_schema(), rings_check, build_rings),
          "wedge": WEDGE}


def build_scene(case, device) -> Scene:
    """The case's scene, its particles stored in ``solver.particle_order``: ``scene`` (the builder's
    order, column by column) or ``morton`` (Z-order of the initial positions on cells dx wide)."""
    scene = SCENES[case["case.scene"]].build(case, device)
    if case["solver.particle_order"] == "morton":
        scene = scene.reordered(morton_order(scene.model.x0.numpy(), scene.model.dx))
    return scene
