"""The case-file reference (docs/case-reference.md), generated from the case schema.

Every key of ``warpsph.runtime.case.COMMON`` (the sections every scene has) and of each scene's
``SceneType.schema`` (``warpsph.scenes.SCENES``) is listed with its type, its default (or
"required"), the rule its value must satisfy and its doc string, all read from the `Key` records.
Regenerate the file with::

    .venv/bin/python -m warpsph.runtime.case_doc > docs/case-reference.md

``tests/unit/test_case_reference.py`` fails when the file differs from :func:`case_reference`.
Nothing here compiles a Warp kernel.
"""

from __future__ import annotations

import inspect
import sys

from warpsph.runtime.case import COMMON
from warpsph.scenes import SCENES
from warpsph.schema import Key

COMMAND = ".venv/bin/python -m warpsph.runtime.case_doc > docs/case-reference.md"

_TYPES = {float: "number", int: "integer", str: "string", bool: "boolean"}


def _type_name(t) -> str:
    if isinstance(t, tuple):
        return " or ".join(_type_name(x) for x in t)
    return _TYPES.get(t, getattr(t, "__name__", str(t)))


def _literal(value) -> str:
    """A default as it would be written in a case file (TOML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def _cell(text: str, code: bool = False) -> str:
    """Text for a Markdown table cell, on one line: pipes escaped, and backslashes outside a code span."""
    text = " ".join(str(text).split())
    if not code:
        text = text.replace("\\", "\\\\")
    return text.replace("|", "\\|")


def _rule(key: Key) -> str:
    parts = []
    if key.rule:
        parts.append(key.rule)
    elif key.check is not None:
        parts.append("checked (see the description)")
    if key.hook:
        parts.append("names a function in `case.hooks`")
    return "; ".join(parts)


def _section(name: str, keys: dict) -> list[str]:
    lines = [f"### [{name}]", "", "| key | type | default | rule | description |", "|---|---|---|---|---|"]
    for k, key in keys.items():
        default = "required" if key.default is None else f"`{_cell(_literal(key.default), code=True)}`"
        lines.append(f"| `{name}.{k}` | {_type_name(key.type)} | {default} | {_cell(_rule(key)) or '–'} | "
                     f"{_cell(key.doc) or '–'} |")
    lines.append("")
    return lines


def _scene_summary(name: str) -> str:
    """The title of the scene module's docstring: its first paragraph up to the first ':', ';' or '. '
    outside parentheses (e.g. "The vibrating cantilever (SPEC 7.1, paper section IV.A)")."""
    module = inspect.getmodule(SCENES[name].build)
    doc = inspect.getdoc(module) if module is not None else None
    if not doc:
        return ""
    text = " ".join(doc.split("\n\n", 1)[0].split())
    depth = 0
    for k, c in enumerate(text):
        depth += (c == "(") - (c == ")")
        if depth == 0 and (c in ":;" or (c == "." and text[k + 1: k + 2] in ("", " "))):
            return text[:k] + "."
    return text


def case_reference() -> str:
    """docs/case-reference.md: every case key, per scene and section, from the schema."""
    out = [
        f"<!-- Generated from the case schema by `{COMMAND}`; do not edit by hand. -->",
        "",
        "# Case file reference",
        "",
        f"Generated from the case schema (`warpsph/runtime/case.py` `COMMON`, each scene's `schema` in "
        f"`warpsph/scenes/`) by `{COMMAND}`; `tests/unit/test_case_reference.py` fails when this file is stale.",
        "",
        "A case file is TOML: one table a section, `[section]`, and `key = value` lines. Any key can be "
        "overridden on the command line with `--set section.key=VALUE` (a TOML literal; a bare word is a string). "
        "A key with a default may be left out; a section whose keys all have defaults may be left out. "
        "Types: a number accepts an integer; an integer accepts a whole number. Checks that combine several keys "
        "(MUSCL option against scheme, fixed time step against the acoustic limit, output intervals against the "
        "probe interval, scene geometry) are described in docs/user-guide.md.",
        "",
        "Scenes: " + ", ".join(f"`{name}`" for name in SCENES) + " (`case.scene`).",
        "",
        "## Every scene",
        "",
        "The sections below belong to every case, whatever its scene.",
        "",
    ]
    for sec, keys in COMMON.items():
        out += _section(sec, keys)
    for name, scene in SCENES.items():
        out += [f"## Scene `{name}`", ""]
        summary = _scene_summary(name)
        if summary:
            out += [summary, ""]
        own = ", ".join(f"[{sec}]" + (" (in place of the common one)" if sec in COMMON else "") for sec in scene.schema)
        out += [f"Its own sections, besides those of every scene: {own}.", ""]
        for sec, keys in scene.schema.items():
            out += _section(sec, keys)
    return "\n".join(out).rstrip("\n") + "\n"


def main(argv=None) -> int:
    sys.stdout.write(case_reference())
    return 0


if __name__ == "__main__":
    sys.exit(main())
