"""solver.formulation: the named defaults of the consistency options (warpsph.schemes.base.FORMULATIONS and the
scenes' presets), resolved when a case validates; a key the case sets keeps its value."""

from pathlib import Path

import pytest

import warpsph
from warpsph.schemes.base import FORMULATIONS, LEAPFROG_CFL, QUADRATIC_MAX_CFL, QUADRATIC_MAX_CFL_EXTRAPOLATED

CASES = Path(__file__).resolve().parents[2] / "cases"
KEYS = ("solver.formulation", "solver.gradient", "solver.momentum", "solver.integrator", "solver.cfl", "geometry.clamp")


def _beam(**over):
    case = warpsph.load_case(CASES / "beam.toml", over)
    return tuple(case[k] for k in KEYS)


def test_the_beam_defaults_to_the_accurate_formulation():
    assert _beam() == ("accurate", "quadratic", "consistent", "leapfrog", LEAPFROG_CFL, "ghosts")
    assert _beam(**{"solver.integrator": "midpoint"})[4] == QUADRATIC_MAX_CFL
    assert _beam(**{"solver.integrator": "extrapolated"})[4] == QUADRATIC_MAX_CFL_EXTRAPOLATED


def test_the_paper_formulation_is_one_setting_away():
    assert _beam(**{"solver.formulation": "paper"}) == ("paper", "linear", "paper", "midpoint", 0.3, "particles")


def test_a_key_the_case_sets_keeps_its_value():
    assert _beam(**{"geometry.clamp": "particles", "solver.cfl": 0.15}) == (
        "accurate", "quadratic", "consistent", "leapfrog", 0.15, "particles")
    assert _beam(**{"solver.formulation": "paper", "solver.momentum": "consistent"})[1:3] == ("linear", "consistent")


@pytest.mark.parametrize("name,formulation", [("beam", "accurate"), ("rings", "paper"), ("wedge", "accurate")])
def test_a_case_without_the_key_takes_the_scene_s_formulation(tmp_path, name, formulation):
    """The beam and the wedge default to the accurate formulation (on the wedge the plate's: the water keeps the
    linear fit and the paper's momentum); the rings to the paper's (the quadratic fit was measured unstable on
    that impact). The shipped files say so, and a case that names none gets the same."""
    text = (CASES / f"{name}.toml").read_text()
    assert f'formulation = "{formulation}"' in text
    bare = tmp_path / f"{name}.toml"
    bare.write_text(text.replace(f'formulation = "{formulation}"', "").replace("cfl = 0.3", ""))
    case = warpsph.load_case(bare)
    assert (case["solver.formulation"], case["solver.gradient"], case["solver.momentum"]) == (
        (formulation, "quadratic", "consistent") if formulation == "accurate" else (formulation, "linear", "paper"))


def test_every_formulation_names_valid_options():
    for name, options in FORMULATIONS.items():
        case = warpsph.load_case(CASES / "beam.toml", {"solver.formulation": name})
        for key, value in options.items():
            assert case[key] == (LEAPFROG_CFL if value is None else value)  # None: the leapfrog's (accurate)


def test_a_bad_formulation_is_reported_with_the_other_problems():
    with pytest.raises(warpsph.CaseError) as err:
        warpsph.load_case(CASES / "beam.toml", {"solver.formulation": "best", "solver.alpha": 3})
    assert len(err.value.problems) == 2 and "solver.formulation = 'best'" in str(err.value)
    with pytest.raises(warpsph.CaseError, match="solver.formulation = 'paper' has it"):
        warpsph.load_case(CASES / "beam.toml", {"solver.integrator": "extrapolated",
                                                 "solver.midpoint_gradients": "previous_step"})
