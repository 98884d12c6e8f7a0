"""docs/case-reference.md is generated from the case schema (`warpsph.runtime.case_doc`): it must match
what the generator writes now, and name every key of every scene."""

import difflib
from pathlib import Path

from warpsph.runtime.case import COMMON
from warpsph.runtime.case_doc import COMMAND, case_reference
from warpsph.scenes import SCENES

DOC = Path(__file__).resolve().parents[2] / "docs" / "case-reference.md"


def _parts(text: str) -> dict:
    """The level-2 sections of the reference by heading."""
    parts = {}
    for chunk in ("\n" + text).split("\n## ")[1:]:
        head, _, body = chunk.partition("\n")
        parts[head.strip()] = body
    return parts


def test_case_reference_is_up_to_date():
    written, expected = DOC.read_text(), case_reference()
    if written != expected:
        diff = "".join(list(difflib.unified_diff(written.splitlines(True), expected.splitlines(True),
                                                 "docs/case-reference.md", "case_reference()"))[:60])
        raise AssertionError(f"docs/case-reference.md is stale; regenerate it with\n    {COMMAND}\n{diff}")


def test_every_key_of_every_scene_is_in_the_reference():
    parts = _parts(DOC.read_text())
    assert "Every scene" in parts
    missing = [f"{sec}.{k} (every scene)" for sec, keys in COMMON.items() for k in keys
               if f"`{sec}.{k}`" not in parts["Every scene"]]
    for name, scene in SCENES.items():
        body = parts.get(f"Scene `{name}`")
        assert body is not None, f"no section for scene {name!r}"
        missing += [f"{sec}.{k} (scene {name})" for sec, keys in scene.schema.items() for k in keys
                    if f"`{sec}.{k}`" not in body]
    assert not missing, "keys missing from the case reference: " + ", ".join(missing)
