"""warpsph: SPH for elastic structures on NVIDIA Warp (CPU and CUDA).

Python API::

    import warpsph
    case = warpsph.load_case("cases/beam.toml", {"geometry.resolution": 6})
    result = warpsph.run(case, device="cpu", out="beam.h5")
    print(result.summary)
    warpsph.resume("beam.h5", overrides={"time.end": 0.02})  # continue from the last checkpoint
"""

__version__ = "0.1.0"

import warp as _wp  # noqa: E402

_wp.config.quiet = True  # Warp < 1.19
_wp.config.log_level = getattr(_wp, "LOG_WARNING", 30)  # Warp >= 1.19: no banner, no module-load lines

from .case import CaseError, load_case  # noqa: E402
from .runner import resume, run  # noqa: E402

__all__ = ["CaseError", "load_case", "resume", "run", "__version__"]
