"""The generated parts of ``docs/scenario.md``, from the core's schema (``lfsmc._lfsmc.SCHEMA``).

``python -m lfsmc._schema_docs [PATH]`` rewrites them in place (PATH: by default the
checkout's ``docs/scenario.md``); with ``--check`` it changes nothing and exits 1 where the file
differs from what the schema gives (``tests/test_schema.py`` checks the same). Each part lies
between ``<!-- schema:NAME ... -->`` and ``<!-- /schema:NAME -->``.
"""

import json
import re
import sys
from pathlib import Path
from typing import Any

from lfsmc import _lfsmc

DOC = Path(__file__).resolve().parents[2] / "docs" / "scenario.md"

REGIONS = ("defaults", "wheels", "keys", "rules")

_BEGIN = "<!-- schema:{} (generated from the core's schema by `python -m lfsmc._schema_docs`; do not edit) -->"
_END = "<!-- /schema:{} -->"

_SECTION_DOCS = dict(_lfsmc.SECTIONS)
_CONSTANTS = {
    "MAX_RECORD_SAMPLES": _lfsmc.MAX_RECORD_SAMPLES,
    "MAX_RUN_SAMPLES": _lfsmc.MAX_RUN_SAMPLES,
    "MAX_SUBSTEPS": _lfsmc.MAX_SUBSTEPS,
    "COINCIDENT_DISTANCE": _lfsmc.COINCIDENT_DISTANCE,
}


def _value(value: Any) -> str:
    """A default as TOML (and the file) writes it; floats as ``repr``, so they read back."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def _comment(key: dict[str, Any]) -> str:
    """``doc [unit], rule``."""
    unit = f" [{key['unit']}]" if key["unit"] else ""
    return f"{key['doc']}{unit}, {key['rule']}"


def _toml(sections: list[tuple[str, list[tuple[dict[str, Any], Any]]]]) -> str:
    """A TOML block of sections with one commented line a key, comments aligned by section."""
    out = ["```toml"]
    for i, (path, entries) in enumerate(sections):
        lines = [(f"[{path}]", _SECTION_DOCS[path])]
        lines += [(f"{k['name']} = {_value(value)}", _comment(k)) for k, value in entries]
        width = max(len(text) for text, _ in lines) + 2
        if i:
            out.append("")
        out += [f"{text:<{width}}# {comment}" for text, comment in lines]
    out.append("```")
    return "\n".join(out)


def _keys_of(section: str) -> list[dict[str, Any]]:
    return [k for k in _lfsmc.SCHEMA if k["section"] == section]


def _defaults() -> str:
    """Every section with its defaults; of ``[plant]`` only ``kind`` (the rest: ``wheels``)."""
    sections = []
    for path, _ in _lfsmc.SECTIONS:
        keys = _keys_of(path)
        if path == "plant":
            keys = keys[:1]
        sections.append((path, [(k, k["default"]) for k in keys]))
    return _toml(sections)


def _wheels() -> str:
    """``[plant]`` with ``kind = "wheels"`` and its wheel-level keys."""
    entries = [(k, "wheels" if k["name"] == "kind" else k["default"]) for k in _keys_of("plant")]
    return _toml([("plant", entries)])


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _type(key: dict[str, Any]) -> str:
    return {"float": "float", "int": "integer", "choice": "string", "bool": "boolean"}.get(key["kind"]) or f"{key['length']} floats"


def _keys() -> str:
    """The table of every key."""
    rows = [
        "| key | type | default | unit | rule | meaning |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for k in _lfsmc.SCHEMA:
        cells = [f"`{k['key']}`", _type(k), f"`{_value(k['default'])}`", k["unit"], k["rule"], k["doc"]]
        rows.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(rows)


def _with_constants(text: str) -> str:
    """``MAX_RUN_SAMPLES`` -> ``MAX_RUN_SAMPLES = 1000000000``."""
    return re.sub(r"\b[A-Z_]{6,}\b", lambda m: f"{m[0]} = {_CONSTANTS[m[0]]!r}" if m[0] in _CONSTANTS else m[0], text)


def _rules() -> str:
    """The rules across keys, and the limits."""
    out = ["Rules across keys, in the order they are checked (a broken one names its keys):", ""]
    for rule in _lfsmc.RULES:
        where = f"with `[{rule['scope']}]`" if rule["scope"] else "on the whole scenario, last"
        out.append(f"- `{', '.join(rule['keys'])}` ({where}): {_with_constants(rule['doc'])}.")
    out += [
        "",
        f"A full record (`simulate`) holds at most {_CONSTANTS['MAX_RECORD_SAMPLES']} samples "
        f"(`MAX_RECORD_SAMPLES`); metrics-only runs (sweeps) allow up to "
        f"{_CONSTANTS['MAX_RUN_SAMPLES']} (`MAX_RUN_SAMPLES`).",
    ]
    return "\n".join(out)


def regions() -> dict[str, str]:
    """Every generated part of the docs, by name."""
    return {"defaults": _defaults(), "wheels": _wheels(), "keys": _keys(), "rules": _rules()}


def _pattern(name: str) -> re.Pattern[str]:
    return re.compile(re.escape(_BEGIN.format(name)) + r"\n(.*?)\n?" + re.escape(_END.format(name)), re.DOTALL)


def committed(text: str) -> dict[str, str | None]:
    """The parts as ``text`` has them (``None`` where a part's markers are missing)."""
    found = {}
    for name in REGIONS:
        match = _pattern(name).search(text)
        found[name] = match[1] if match else None
    return found


def update(text: str) -> str:
    """``text`` with every part regenerated (each part's markers must be there)."""
    for name, body in regions().items():
        text, n = _pattern(name).subn(lambda _: f"{_BEGIN.format(name)}\n{body}\n{_END.format(name)}", text)
        if n != 1:
            raise SystemExit(f"the markers of part {name!r} are not there exactly once")
    return text


def main(argv: list[str]) -> int:
    paths = [a for a in argv if a != "--check"]
    doc = Path(paths[0]) if paths else DOC
    text = doc.read_text(encoding="utf-8")
    new = update(text)
    if "--check" in argv:
        if new != text:
            print(f"{doc}: differs from the schema; run python -m lfsmc._schema_docs", file=sys.stderr)
            return 1
        return 0
    if new != text:
        from lfsmc._files import write_text

        write_text(doc, new)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
