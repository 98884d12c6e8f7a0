"""The vocabulary of case schemas: `Key` (type, default, range check and doc of one case key) and
`CaseError` (every problem found with a case or a run file, one line each). Pure Python: the scenes
declare their keys with it, `run/case.py` validates against them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable


class CaseError(ValueError):
    """A case that cannot be run; ``problems`` lists every reason, one line each."""

    def __init__(self, problems):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("; ".join(self.problems))


@dataclass(frozen=True)
class Key:
    type: type | tuple
    default: Any = None  # None: required
    check: Callable[[Any], bool] | None = None
    rule: str = ""  # what check demands, for the message
    doc: str = ""
    hook: bool = False  # a non-empty value names a function in the case's hooks file


#: the default of a key that ``solver.formulation`` sets (`warpsph.schemes.base.FORMULATIONS`, a scene's presets)
FROM_FORMULATION = "(solver.formulation)"
