"""Case files: TOML, validated against a schema, with ``--set section.key=value`` overrides,
named built-in formulas (the beam's ``initial.velocity = "first_mode"``) and, for other formulas,
an explicit hooks file (a few lines of Python next to the case).

Every problem found is reported at once in a :class:`CaseError`, one line each: wrong types,
values out of range, unknown sections and keys (with the nearest valid name), missing
sections and required keys, and inconsistent combinations (a fixed time step above the
acoustic limit cfl h / c_l, output intervals that do not fit the probe interval, hook
functions that do not exist). Nothing here compiles a Warp kernel.

A hooks file is code that runs with the user's permissions, so it is treated as such: its path
must resolve (symlinks and '..' followed) inside the case file's folder unless the caller allows
otherwise, it is imported only after every other check passed, at most once per loaded case (the
module is kept on the :class:`Case`), never with ``hooks=False`` (a resumed run, whose state
comes from a checkpoint), and a ``SystemExit`` or other exception raised while importing or
calling it is a :class:`CaseError`, not an exit.
"""

from __future__ import annotations

import copy
import difflib
import importlib.util
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from warpsph.schema import FROM_FORMULATION, CaseError, Key

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from warpsph.scenes import SCENES
from warpsph.schemes.base import FORMULATIONS, GRADIENT_OPTIONS, MOMENTUM_OPTIONS, MUSCL_OPTIONS, formulation_options
from warpsph.solver import INTEGRATORS, MIDPOINT_GRADIENTS, option_problems


def _pos(v):
    return v > 0


def _nonneg(v):
    return v >= 0


def _file_name(v):
    return bool(v) and not any(c in v for c in "/\\:") and v not in (".", "..")


def _growth(v):
    return v == 0 or v > 1


#: the default of solver.formulation: the scene's (`SceneType.formulation`)
FROM_SCENE = "(the scene's)"

COMMON = {
    "case": {
        "name": Key(str, "case", _file_name, "a non-empty file name (no '/', '\\' or ':')", "run name"),
        "scene": Key(str, doc="scene builder: beam | rings | wedge"),
        "hooks": Key(str, "", doc="Python file with the hook functions, relative to the case file and inside its folder "
                     "(symlinks and '..' resolved; a path outside needs --allow-outside-hooks). It is code: warpsph "
                     "imports and runs it with your permissions, once the rest of the case validates and only when a "
                     "hook key names one of its functions (docs/user-guide.md, 'Hooks are code'); empty = none"),
    },
    "time": {
        "end": Key(float, check=_pos, rule="> 0", doc="simulated time [s] after the scene's time origin (first contact for the wedge)"),
        "dt": Key(float, 0.0, _nonneg, ">= 0", "fixed time step [s]; 0 = acoustic CFL"),
        "dt_beyond_cfl": Key(bool, False, doc="accept a fixed time.dt above the acoustic limit solver.cfl h / c_l "
                             "(stability studies: cases/sweeps/beam_cfl.toml, validation/stability/cfl_limit.py)"),
        "probe_interval": Key(float, 1.0e-5, _pos, "> 0", "probe sampling interval [s]"),
        "snapshot_interval": Key(float, 0.0, _nonneg, ">= 0", "snapshot interval [s]; 0 = first and last only"),
        "checkpoint_interval": Key(float, 0.0, _nonneg, ">= 0",
                                   "checkpoint interval [s]; 0 = with every snapshot (and always at the end)"),
        "progress_interval": Key(float, 5.0, _pos, "> 0", "wall seconds between progress lines"),
    },
    "solver": {
        "scheme": Key(str, "delta", lambda v: v in MUSCL_OPTIONS, "one of " + ", ".join(MUSCL_OPTIONS)),
        "muscl": Key(str, "none", doc="MUSCL option: none | pu (riemann_p) | test1, test2 (riemann_sigma)"),
        "formulation": Key(str, FROM_SCENE, lambda v: v in FORMULATIONS, "one of " + ", ".join(FORMULATIONS),
                           "the defaults of solver.gradient, solver.momentum, solver.integrator, solver.cfl and the "
                           "beam's geometry.clamp: accurate (quadratic, consistent, leapfrog, 0.3, ghost clamp) | paper "
                           "(the paper's equations: linear, paper, midpoint, 0.3, particle clamp); by default the scene's (beam: "
                           "accurate; rings, wedge: paper, where the quadratic fit was measured unstable)"),
        "gradient": Key(str, FROM_FORMULATION, lambda v: v in GRADIENT_OPTIONS, "one of " + ", ".join(GRADIENT_OPTIONS),
                        "renormalised-gradient fit: linear (eq. 19-20) | quadratic (docs/PHYSICS.md)"),
        "momentum": Key(str, FROM_FORMULATION, lambda v: v in MOMENTUM_OPTIONS, "one of " + ", ".join(MOMENTUM_OPTIONS),
                        "central sums: paper (eq. 16-17, 28-29, 42-43) | consistent (docs/PHYSICS.md)"),
        "alpha": Key(float, 0.5, lambda v: 0 <= v <= 1, "in [0, 1] (the time step covers the viscous limit up to 1)",
                     "delta-SPH artificial viscosity"),
        "delta": Key(float, 0.1, lambda v: 0 <= v <= 1, "in [0, 1] (the time step covers the diffusive limit up to 1)",
                     "delta-SPH density diffusion"),
        "artificial_stress": Key(float, 0.0, lambda v: 0 <= v <= 1, "in [0, 1]",
                                 "epsilon of Gray, Monaghan & Swift's artificial stress between particles of one "
                                 "solid in tension (n = 4); 0: none"),
        "cfl": Key(float, FROM_FORMULATION, lambda v: 0 < v <= 1.0, "in (0, 1]",
                   "Courant number on c_l + |U| (solver.formulation: accurate 0.3 with the leapfrog, 0.2 with the "
                   "midpoint, 0.1 with the extrapolated integrator; paper 0.3)"),
        "h_over_dx": Key(float, 1.5, lambda v: 1.0 <= v <= 3.0, "in [1, 3]", "smoothing length / spacing"),
        "midpoint_gradients": Key(str, "fresh", lambda v: v in MIDPOINT_GRADIENTS, "one of " + ", ".join(MIDPOINT_GRADIENTS),
                                  "fresh (the renormalisation pass at every evaluation) | step_start (the midpoint "
                                  "reuses the step start's; one pair loop fewer a step) | previous_step (integrator "
                                  "extrapolated: the previous step's, from its one pair loop; docs/results.md, "
                                  "'Steppers')"),
        "integrator": Key(str, FROM_FORMULATION, lambda v: v in INTEGRATORS, "one of " + ", ".join(INTEGRATORS),
                          "leapfrog (kick-drift-kick, one evaluation a step; solver.momentum = 'consistent') | "
                          "midpoint (explicit midpoint, two evaluations a step) | extrapolated (the midpoint "
                          "extrapolated from the last two steps: one evaluation a step); solver.formulation: "
                          "accurate leapfrog, paper midpoint (docs/results.md, 'Steppers')"),
        "fast_math": Key(bool, False, doc="CUDA's approximate division and square root in the two pair loops "
                         "(--use_fast_math; ignored on the CPU; docs/results.md, 'Block, NVIDIA H100')"),
        "particle_order": Key(str, "scene", lambda v: v in ("scene", "morton"), "scene or morton",
                              "storage order: scene (the builder's lattice order) | morton (Z-order of the initial "
                              "positions; it measured no faster than scene on the CPU or an H100); outputs are in the "
                              "scene's order either way"),
    },
    "run": {
        "max_energy_growth": Key(float, 100.0, _growth, "0 (off) or > 1",
                                 "guard: stop when the kinetic energy exceeds this multiple of its early maximum"),
    },
}


@dataclass
class Case:
    data: dict
    path: Path | None
    text: str
    schema: dict
    #: False: the hooks file is never imported and `formula` gives no hook (a resumed run's state comes
    #: from its checkpoint, so the builders need no initial formula that only a hook computes)
    hooks_enabled: bool = True
    allow_outside_hooks: bool = False
    _hooks_module: object = field(default=None, repr=False, compare=False)

    def __getitem__(self, dotted: str):
        sec, key = dotted.split(".", 1)
        return self.data[sec][key]

    def formula(self, dotted: str) -> Callable | None:
        """What key ``dotted`` computes with: the scene's built-in of that name, else the hook function
        of that name (None when the key is empty, or names a hook and hooks are off)."""
        name = self[dotted]
        if not name:
            return None
        builtin = _builtins(self.data["case"]["scene"], dotted).get(name)
        if builtin is not None:
            return builtin
        return self.hook(dotted) if self.hooks_enabled else None

    def hook(self, dotted: str) -> Callable:
        """The function named by key ``dotted`` in the case's hooks file; calling it turns any exception,
        ``SystemExit`` included (not ``KeyboardInterrupt``), into a :class:`CaseError`."""
        name = self[dotted]
        if not self.hooks_enabled:
            raise CaseError(f"{dotted} = {name!r}: hooks are off for this case (hooks=False)")
        fn = getattr(self.hooks_module(), name, None)
        if not callable(fn):
            raise CaseError(f"{dotted}: {self.hooks_file().name} has no function {name!r}")
        return _guarded(dotted, name, fn)

    def hooks_file(self) -> Path:
        """The resolved path of case.hooks; CaseError listing what is wrong with it (nothing is imported)."""
        problems = _hooks_file_problems(self.data["case"]["hooks"], self.path, self.allow_outside_hooks)
        if problems:
            raise CaseError(problems)
        return _hooks_path(self.data["case"]["hooks"], self.path)

    def hooks_module(self):
        """The imported hooks file, imported on the first call only (so once per loaded case)."""
        if self._hooks_module is None:
            if not self.hooks_enabled:
                raise CaseError("case.hooks: hooks are off for this case (hooks=False)")
            if not self.data["case"]["hooks"]:
                raise CaseError("case.hooks is empty: no hooks file to import")
            self._hooks_module = _import_hooks(self.hooks_file())
        return self._hooks_module


def _builtins(scene: str, dotted: str) -> dict:
    """The named built-in formulas of key ``dotted`` in ``scene`` ({name: function})."""
    return SCENES[scene].formulas.get(dotted, {}) if scene in SCENES else {}


def _hooks_path(hooks: str, path: Path | None) -> Path:
    base = path.parent if path else Path.cwd()
    return (base / hooks).resolve()


def _hooks_file_problems(hooks: str, path: Path | None, allow_outside: bool) -> list:
    """What is wrong with the case.hooks path ``hooks`` of the case file ``path``, without reading the file."""
    folder = (path.parent if path else Path.cwd()).resolve()
    file = _hooks_path(hooks, path)
    problems = []
    if file.suffix != ".py":
        problems.append(f"case.hooks: {file.name} is not a Python file (.py)")
    if not allow_outside and not file.is_relative_to(folder):
        problems.append(f"case.hooks = {hooks!r} is {file}, outside the case file's folder {folder}: a hooks file is "
                        "code that runs with your permissions; move it beside the case, or allow it with "
                        "--allow-outside-hooks (allow_outside_hooks=True)")
    if file.is_dir():
        problems.append(f"case.hooks: {file} is a directory, not a Python file")
    elif not file.is_file():
        problems.append(f"case.hooks: file not found: {file}")
    return problems


def _import_hooks(file: Path):
    spec = importlib.util.spec_from_file_location(f"warpsph_hooks_{file.stem}", file)
    if spec is None or spec.loader is None:
        raise CaseError(f"case.hooks: {file.name} is not a Python file (.py)")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # a user's file, SystemExit included: report, do not exit or trace back
        raise CaseError(f"case.hooks: {file.name} failed to load: {type(exc).__name__}: {exc}") from exc
    return module


def _guarded(dotted: str, name: str, fn: Callable) -> Callable:
    """``fn`` whose exceptions (SystemExit included, KeyboardInterrupt not) are a CaseError naming the key."""

    def call(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (KeyboardInterrupt, CaseError):
            raise
        except BaseException as exc:  # a user's function: report, do not exit or trace back
            raise CaseError(f"{dotted}: hook {name!r} failed: {type(exc).__name__}: {exc}") from exc

    call.__name__ = getattr(fn, "__name__", name)
    return call


def parse_value(text: str):
    """A TOML literal (``1e-3``, ``true``, ``"x"``, ``[1, 2]``); a bare word is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _nearest(name, options):
    m = difflib.get_close_matches(name, list(options), n=1, cutoff=0.5)
    return f" (did you mean {m[0]!r}?)" if m else ""


def _coerce(value, key: Key):
    want = key.type
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if want is int and isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, bool) and want is not bool:
        raise TypeError
    if not isinstance(value, want):
        raise TypeError
    if want is float and not math.isfinite(value):
        raise TypeError
    return value


def _typename(t):
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(t, str(t))


def _apply_overrides(data: dict, overrides: dict, problems: list):
    for dotted, value in (overrides or {}).items():
        if "." not in dotted:
            problems.append(f"--set {dotted}: expected section.key=value")
            continue
        sec, key = dotted.split(".", 1)
        data.setdefault(sec, {})
        if not isinstance(data[sec], dict):
            problems.append(f"--set {dotted}: [{sec}] is not a section")
            continue
        data[sec][key] = value


def _check_section(sec: str, given, keys: dict, out: dict, problems: list):
    """Type and range of every key of one section; fills ``out`` with values and defaults."""
    required = [k for k, spec in keys.items() if spec.default is None]
    if given is None:
        if required:
            problems.append(f"section [{sec}] is missing; it needs {', '.join(required)}")
            return
        given = {}
    for k in given:
        if k not in keys:
            problems.append(f"unknown key {sec}.{k}{_nearest(k, keys)}")
    for k, spec in keys.items():
        if k not in given:
            if spec.default is None:
                problems.append(f"{sec}.{k} is required ({spec.doc})" if spec.doc else f"{sec}.{k} is required")
            else:
                out[k] = spec.default
            continue
        try:
            v = _coerce(given[k], spec)
        except TypeError:
            problems.append(f"{sec}.{k} must be {_typename(spec.type)}, got {given[k]!r}")
            continue
        if spec.check is not None and not spec.check(v):
            problems.append(f"{sec}.{k} = {v!r}: must be {spec.rule}")
            continue
        out[k] = v


def _check_intervals(out: dict) -> list:
    """Output intervals against the run length and the probe interval."""
    t, problems = out["time"], []
    if t["probe_interval"] > t["end"]:
        problems.append("time.probe_interval is longer than time.end")
    for k in ("snapshot_interval", "checkpoint_interval"):
        if 0 < t[k] < t["probe_interval"]:
            problems.append(f"time.{k} = {t[k]:g} s is shorter than time.probe_interval = {t['probe_interval']:g} s "
                            "(outputs happen at the first probe time on or after each scheduled time); use 0 or at least the "
                            "probe interval")
    return problems


def _check_dt(out: dict, acoustic) -> list:
    """A fixed dt against the probe interval and the CFL limit."""
    t, s, problems = out["time"], out["solver"], []
    if t["dt"] <= 0:
        return problems
    if t["dt"] > 0.5 * t["probe_interval"]:
        problems.append(f"time.dt = {t['dt']:g} s must be at most half of time.probe_interval "
                        f"({0.5 * t['probe_interval']:g} s): a probe interval holds an even number of steps")
    if acoustic is not None and not t["dt_beyond_cfl"]:
        h, c = acoustic(out)
        limit = s["cfl"] * h / c
        if t["dt"] > limit * (1 + 1e-9):
            problems.append(f"time.dt = {t['dt']:g} s exceeds the acoustic limit solver.cfl h / c_l = "
                            f"{s['cfl']:g} x {h:.4g} m / {c:.5g} m/s = {limit:.4g} s (time.dt_beyond_cfl = true "
                            "accepts it, for stability studies)")
    return problems


def _hook_keys(out: dict, schema: dict) -> list:
    """The non-empty hook keys of ``out``, dotted."""
    return [f"{sec}.{k}" for sec, keys in schema.items() for k, spec in keys.items()
            if spec.hook and out.get(sec, {}).get(k)]


def _check_hook_syntax(out: dict, schema: dict, path: Path | None, hooks: bool, allow_outside: bool) -> list:
    """Hook keys and case.hooks without running anything: each hook key is a built-in's name or a
    function name (an identifier) with a hooks file; the hooks file's path (with ``hooks`` only)."""
    scene, hooks_file, problems = out["case"]["scene"], out["case"]["hooks"], []
    for dotted in _hook_keys(out, schema):
        name, builtins = out[dotted.split(".")[0]][dotted.split(".")[1]], _builtins(scene, dotted)
        if name in builtins:
            continue
        known = f"a built-in ({', '.join(builtins)}){_nearest(name, builtins)}" if builtins else "a built-in"
        if not name.isidentifier():
            problems.append(f"{dotted} = {name!r}: must be {known} or the name of a function in case.hooks")
        elif not hooks_file:
            problems.append(f"{dotted} = {name!r} is not {known}; a hook function needs case.hooks (a Python file)")
    if hooks_file and hooks:
        problems += _hooks_file_problems(hooks_file, path, allow_outside)
    return problems


def _check_hook_functions(case: Case) -> list:
    """Imports the hooks file (once; kept on ``case``) and checks that every hook key's function exists."""
    named = [d for d in _hook_keys(case.data, case.schema) if case[d] not in _builtins(case["case.scene"], d)]
    if not named:
        return []
    problems = []
    for dotted in named:
        try:
            case.hook(dotted)
        except CaseError as exc:
            problems += [p for p in exc.problems if p not in problems]
    return problems


class _AlreadyReported(KeyError):
    """A consistency check read a key whose own problem is already listed."""


class _Reported(dict):
    """A section of checked values; a key that failed its own check raises :class:`_AlreadyReported`."""

    def __missing__(self, key):
        raise _AlreadyReported(key)


def _apply_formulation(out: dict, scene_type) -> None:
    """Replace every ``FROM_FORMULATION`` default by the value ``solver.formulation`` gives it (the scene's own
    formulation where the case names none). A key the case sets keeps its value; with a formulation or an
    integrator already reported as bad, the paper's values and the midpoint's stand in."""
    s = out["solver"]
    if s.get("formulation") == FROM_SCENE:
        s["formulation"] = scene_type.formulation if scene_type is not None else "paper"
    formulation = s.get("formulation", "paper")
    integrator = s.get("integrator", FROM_FORMULATION)
    preset = formulation_options(formulation, None if integrator == FROM_FORMULATION else integrator)
    if scene_type is not None:
        preset.update(scene_type.presets.get(formulation, {}))
    for dotted, value in preset.items():
        sec, key = dotted.split(".", 1)
        if out.get(sec, {}).get(key) == FROM_FORMULATION:
            out[sec][key] = value


def _check_options(out: dict) -> list:
    """How the solver options combine (`solver.option_problems`, the one copy of those rules)."""
    s = out["solver"]
    return option_problems(s["scheme"], s["muscl"], s["gradient"], s["momentum"], s["integrator"],
                           s["midpoint_gradients"], s.get("cfl"))  # a bad cfl is reported on its own


def validate(raw: dict, overrides: dict | None = None, path: Path | None = None, text: str = "", *,
             allow_outside_hooks: bool = False, hooks: bool = True) -> Case:
    """Check ``raw`` (parsed TOML) with ``overrides`` applied; raise :class:`CaseError` listing every problem.

    The hooks file (case.hooks) is imported only when every other check passed and a hook key names one
    of its functions, once, and kept on the returned case. ``allow_outside_hooks``: accept a hooks file
    outside the folder of ``path`` (the working directory without one). ``hooks=False``: never import it
    (the case's hook keys are checked for syntax only, and the builders use no hook: a resumed run)."""

    problems = []
    data = copy.deepcopy(raw)
    _apply_overrides(data, overrides, problems)

    scene = data.get("case", {}).get("scene") if isinstance(data.get("case"), dict) else None
    schema = dict(COMMON)
    if scene is None:
        problems.append("case.scene is missing (choose one of " + ", ".join(SCENES) + ")")
    elif not isinstance(scene, str) or scene not in SCENES:
        problems.append(f"case.scene: unknown scene {scene!r}{_nearest(str(scene), SCENES)}; choose one of {', '.join(SCENES)}")
        scene = None
    else:
        schema.update(SCENES[scene].schema)

    out = {}
    # without a known scene, only a section that no scene has is unknown (the scene's error says the rest)
    known = schema if scene is not None else {**schema, **{k: v for sc in SCENES.values() for k, v in sc.schema.items()}}
    for sec in data:
        if sec not in known:
            problems.append(f"unknown section [{sec}]{_nearest(sec, known)}")
        elif not isinstance(data[sec], dict):
            problems.append(f"[{sec}] must be a table")
    for sec, keys in schema.items():
        out[sec] = {}
        given = data.get(sec)
        _check_section(sec, given if isinstance(given, dict) or given is None else {}, keys, out[sec], problems)

    _apply_formulation(out, SCENES[scene] if scene is not None else None)

    # a check that reads a key already reported (absent from ``out``) is skipped; the others still run
    acoustic = SCENES[scene].acoustic if scene is not None else None
    checks = [_check_options, _check_intervals, lambda o: _check_dt(o, acoustic),
              lambda o: _check_hook_syntax(o, schema, path, hooks, allow_outside_hooks)]
    if scene is not None:
        checks.insert(1, SCENES[scene].check)
    checked = {sec: _Reported(keys) for sec, keys in out.items()}
    for check in checks:
        try:
            problems += check(checked)
        except _AlreadyReported:
            pass
    if problems:
        raise CaseError(problems)
    if overrides:
        text = text + "\n# --set overrides\n" + "\n".join(f"# {k} = {v!r}" for k, v in overrides.items())
    case = Case(out, path, text, schema, hooks_enabled=hooks, allow_outside_hooks=allow_outside_hooks)
    if hooks:  # last: the hooks file runs only for a case that is otherwise valid
        problems = _check_hook_functions(case)
        if problems:
            raise CaseError(problems)
    return case


def load_case(path, overrides: dict | None = None, *, allow_outside_hooks: bool = False, hooks: bool = True) -> Case:
    """Read, override and validate a case file (the keywords as in :func:`validate`)."""
    path = Path(path)
    if path.is_dir():
        raise CaseError(f"case file {path} is a directory, not a TOML file")
    if not path.is_file():
        raise CaseError(f"case file not found: {path}")
    try:
        text = path.read_bytes().decode("utf-8")  # TOML is UTF-8 whatever the locale
    except UnicodeDecodeError as exc:
        raise CaseError(f"{path.name}: not UTF-8 text (byte {exc.start}: {exc.object[exc.start:exc.start + 1]!r}); "
                        "a case file is TOML, which is UTF-8") from exc
    except OSError as exc:
        raise CaseError(f"{path}: cannot read the case file: {exc.strerror or exc}") from exc
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{path.name}: malformed TOML: {exc}") from exc
    return validate(raw, overrides, path, text, allow_outside_hooks=allow_outside_hooks, hooks=hooks)


def parse_overrides(items, problems: list | None = None) -> dict:
    """``--set`` items as {dotted key: value}. A malformed item raises CaseError, or with ``problems`` is
    listed there and left out (so the case checks can still report the other items' problems)."""
    out, bad = {}, []
    for item in items or []:
        if "=" not in item:
            bad.append(f"--set {item}: expected section.key=value")
            continue
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    if bad and problems is None:
        raise CaseError(bad)
    if problems is not None:
        problems += bad
    return out
