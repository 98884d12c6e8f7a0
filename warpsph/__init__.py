"""warpsph: SPH for elastic structures and fluid-structure impact on NVIDIA Warp (CPU and CUDA).

Python API::

    import warpsph
    case = warpsph.load_case("cases/beam.toml", {"geometry.resolution": 6})
    result = warpsph.run(case, device="cpu", out="out/beam.h5")
    print(result.summary)
    print(warpsph.format_report(warpsph.report("out/beam.h5")))
    warpsph.resume("out/beam.h5", overrides={"time.end": 0.02})  # continue from the last checkpoint

The layers, bottom up (each imports only those below it; docs/architecture.md):
``sim`` (Model, State, fields), ``physics`` (smoothing function, stress, continuity, momentum,
Riemann solvers), ``schemes`` (the pair fluxes), ``engine`` (neighbours, pair loops, time
integration, ghosts), ``solver``, ``scenes`` (beam, rings, wedge), ``runtime`` (case files, the run
loop, checkpoints, output), ``analysis`` (report, stability, sweeps, charts, renders, export), ``cli``.
``references`` (beam theory, Wagner) and ``schema`` (case keys and errors) are pure Python.
"""

import warp as _wp

_wp.config.quiet = True  # Warp < 1.19
_wp.config.log_level = getattr(_wp, "LOG_WARNING", 30)  # Warp >= 1.19: no banner, no module-load lines

from warpsph.analysis.report import format_report, report
from warpsph.runtime.case import Case, load_case
from warpsph.runtime.runner import resume, run
from warpsph.schema import CaseError
from warpsph.schemes import get_scheme
from warpsph.sim.model import Material, Model, State
from warpsph.solver import Solver
from warpsph.version import __version__

__all__ = ["Case", "CaseError", "Material", "Model", "Solver", "State", "format_report", "get_scheme", "load_case",
           "report", "resume", "run", "__version__"]
