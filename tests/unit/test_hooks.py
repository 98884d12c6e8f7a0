"""Hooks are code: a case's hooks file is imported only from the case's folder (unless allowed), only
after the rest of the case validated, once per loaded case, never with ``hooks=False``, and an exit or an
exception from it is a case error. The shipped beam needs no hooks file: ``initial.velocity = "first_mode"``
is a built-in that computes the same floats as the example hook cases/beam_hooks.py. A case file that is
no UTF-8 text, or a directory, is a case error too."""

import shutil
from pathlib import Path

import numpy as np
import pytest

import warpsph
from warpsph.runtime.case import load_case
from warpsph.schema import CaseError
from warpsph.scenes import build_scene

ROOT = Path(__file__).resolve().parents[2]
BEAM = ROOT / "cases" / "beam.toml"
EXAMPLE = ROOT / "cases" / "beam_hooks.py"
TINY = {"geometry.resolution": 4, "time.end": 2e-5, "time.progress_interval": 1e9}

def _marked_hooks(folder: Path, body: str = "") -> Path:
    """``folder/hooks.py``: appends a line to ``imported`` when imported and to ``called`` when its
    ``velocity`` is called (the example's first mode), with ``body`` run at import."""
    folder.mkdir(parents=True, exist_ok=True)
    example = EXAMPLE.read_text()
    text = (f"{example}\n"
            "from pathlib import Path as _P\n"
            "_HERE = _P(__file__).parent\n"
            "with open(_HERE / 'imported', 'a') as _f:\n"
            "    _f.write('import\\n')\n"
            f"{body}\n"
            "def velocity(x, case):\n"
            "    with open(_HERE / 'called', 'a') as f:\n"
            "        f.write('call\\n')\n"
            "    return first_mode_velocity(x, case)\n")
    file = folder / "hooks.py"
    file.write_text(text)
    return file


def _case(folder: Path, hooks: str = "hooks.py", velocity: str = "velocity", extra: str = "") -> Path:
    """A copy of cases/beam.toml in ``folder`` whose initial.velocity names ``velocity`` in ``hooks``."""
    folder.mkdir(parents=True, exist_ok=True)
    text = BEAM.read_text().replace('scene = "beam"\n', f'scene = "beam"\nhooks = "{hooks}"\n', 1)
    text = text.replace('velocity = "first_mode"', f'velocity = "{velocity}"', 1) + extra
    assert f'hooks = "{hooks}"' in text and f'velocity = "{velocity}"' in text
    case = folder / "beam.toml"
    case.write_text(text)
    return case


def _imports(folder: Path) -> int:
    f = folder / "imported"
    return len(f.read_text().splitlines()) if f.exists() else 0


def test_a_hooks_file_outside_the_case_folder_is_refused_unless_allowed(tmp_path):
    """Outside after resolving '..' and symlinks: refused, and not imported; allowed with the flag."""
    outside = tmp_path / "elsewhere"
    _marked_hooks(outside)
    inside = tmp_path / "case"
    inside.mkdir()
    (inside / "link.py").symlink_to(outside / "hooks.py")
    for hooks in ("../elsewhere/hooks.py", str(outside / "hooks.py"), "link.py", "sub/../../elsewhere/hooks.py"):
        case = _case(inside, hooks)
        with pytest.raises(CaseError, match="outside the case file's folder") as err:
            load_case(case)
        assert "--allow-outside-hooks" in str(err.value)
        assert _imports(outside) == 0, hooks
    loaded = load_case(_case(inside, "../elsewhere/hooks.py"), allow_outside_hooks=True)
    assert _imports(outside) == 1 and loaded.formula("initial.velocity") is not None
    # '..' that comes back into the folder stays inside
    _marked_hooks(inside)
    load_case(_case(inside, "../case/hooks.py"))
    assert _imports(inside) == 1


def test_an_invalid_case_never_imports_its_hooks(tmp_path):
    """Every other problem is reported without running the hooks file."""
    _marked_hooks(tmp_path)
    case = _case(tmp_path)
    for overrides in ({"solver.alpha": 2.0}, {"time.probe_interval": 1.0}, {"geometry.resolution": 3},
                      {"solver.sheme": "delta"}, {"material.density": "steel"}):
        with pytest.raises(CaseError):
            load_case(case, overrides)
        assert _imports(tmp_path) == 0, overrides
    # a malformed hook name is a syntax problem: reported without importing
    with pytest.raises(CaseError, match="must be a built-in"):
        load_case(case, {"initial.velocity": "not a name"})
    assert _imports(tmp_path) == 0


def test_hooks_are_imported_once_per_run(tmp_path):
    """Validation and the scene builder share one import (kept on the case); the hook is called once."""
    _marked_hooks(tmp_path)
    case = load_case(_case(tmp_path), TINY)
    assert _imports(tmp_path) == 1
    result = warpsph.run(case, device="cpu", out=tmp_path / "b.h5", log=lambda m: None)
    assert result.status == "ok"
    assert _imports(tmp_path) == 1
    assert len((tmp_path / "called").read_text().splitlines()) == 1


def test_hooks_false_imports_nothing_and_builds_at_rest(tmp_path):
    """A resumed run's case: the hooks file is neither imported nor even required to exist, and the builder
    calls no hook (the velocities come from the checkpoint)."""
    _marked_hooks(tmp_path)
    case = load_case(_case(tmp_path), TINY, hooks=False)
    assert not case.hooks_enabled and case.formula("initial.velocity") is None
    scene = build_scene(case, "cpu")
    assert _imports(tmp_path) == 0 and not (tmp_path / "called").exists()
    assert not np.any(scene.velocity)
    with pytest.raises(CaseError, match="hooks are off"):
        case.hook("initial.velocity")
    assert _imports(tmp_path) == 0
    (tmp_path / "hooks.py").unlink()  # moved since the run started: the stored case still loads
    load_case(_case(tmp_path), TINY, hooks=False)


def test_an_exit_from_a_hook_is_a_case_error(tmp_path):
    """sys.exit at import, or in the hook function, or another BaseException: a CaseError, never an exit."""
    _marked_hooks(tmp_path / "at_import", "import sys\nsys.exit(0)")
    with pytest.raises(CaseError, match="failed to load: SystemExit"):
        load_case(_case(tmp_path / "at_import"))
    (tmp_path / "in_call").mkdir()
    (tmp_path / "in_call" / "hooks.py").write_text("import sys\n\ndef velocity(x, case):\n    sys.exit(0)\n")
    case = load_case(_case(tmp_path / "in_call"), TINY)
    with pytest.raises(CaseError, match="initial.velocity: hook 'velocity' failed: SystemExit"):
        warpsph.run(case, device="cpu", out=tmp_path / "b.h5", log=lambda m: None)
    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "hooks.py").write_text("def velocity(x, case):\n    raise GeneratorExit('no')\n")
    with pytest.raises(CaseError, match="GeneratorExit"):
        build_scene(load_case(_case(tmp_path / "base"), TINY), "cpu")
    (tmp_path / "interrupt").mkdir()
    (tmp_path / "interrupt" / "hooks.py").write_text("raise KeyboardInterrupt\n")
    with pytest.raises(KeyboardInterrupt):  # Ctrl-C still stops warpsph
        load_case(_case(tmp_path / "interrupt"))


@pytest.mark.parametrize("overrides", [{}, {"geometry.resolution": 8, "initial.xi": 3e-5, "initial.k": 4.1},
                                       {"geometry.clamp": "ghosts", "material.youngs_modulus": 7e10,
                                        "material.density": 2700.0, "geometry.length": 0.3}])
def test_built_in_first_mode_equals_the_example_hook_bit_for_bit(tmp_path, overrides):
    """cases/beam.toml's built-in initial velocity is the example hook's, to the last bit."""
    shutil.copy(EXAMPLE, tmp_path)
    hooked = load_case(_case(tmp_path, "beam_hooks.py", "first_mode_velocity"), overrides)
    built_in = load_case(BEAM, overrides)
    assert built_in["initial.velocity"] == "first_mode" and not built_in["case.hooks"]
    a, b = build_scene(hooked, "cpu").velocity, build_scene(built_in, "cpu").velocity
    assert np.any(a) and a.dtype == b.dtype and np.array_equal(a, b)
    x = np.stack([np.linspace(-0.01, 0.6, 1001), np.linspace(-0.02, 0.02, 1001)], axis=1)
    hook, builtin = hooked.formula("initial.velocity"), built_in.formula("initial.velocity")
    assert np.array_equal(hook(x, hooked), builtin(x, built_in))


def test_a_case_file_that_is_not_utf8_or_a_directory_is_a_case_error(tmp_path):
    latin = tmp_path / "latin.toml"
    latin.write_bytes(BEAM.read_text().replace("# Vibrating", "# Vibrating (d\u00e9j\u00e0)").encode("latin-1"))
    with pytest.raises(CaseError, match="not UTF-8 text"):
        load_case(latin)
    with pytest.raises(CaseError, match="is a directory"):
        load_case(tmp_path)
