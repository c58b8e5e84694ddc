"""Put designed numbers into a copy of a config, keeping everything else as it was.

A config is mostly its comments: why each number is what it is (configs/x650.yaml). So the
writer edits lines, not a parsed tree: each value to change (``channels.x.K``,
``extended.f_o``, ``cascade.xy_p``) is a block-mapping line ``key: value  # comment`` found by
its indentation path, and only the value is replaced; comments, order, flow mappings and
blank lines stay. The result is parsed again and must equal the input's mapping with
exactly those values changed, or the line edit is not used.

When a value is not on a line of its own (a flow mapping ``x: {K: [...], f: 4}``, or a
variant that gets it from ``extends:``), the file is regenerated instead: the resolved
mapping (``extends:`` merged) dumped whole, under a header that says so. It loses the
comments, never a key. Either way the caller loads the result with
:func:`mavdq.config.load_controller_config` before trusting it.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from mavdq.config.loader import parse_yaml, read_config_mapping, read_yaml_mapping

Path_ = tuple[str, ...]
Value = float | Sequence[float] | str

HEADER_END = "# The values above were changed; the rest, comments included, is the input config's."
"""the last line of the header :func:`write_config` puts on top: a config tuned again gets a
new header, not a second one"""
HEADER_END_REGENERATED = "# The values above were changed; the rest is the input's, resolved."
"""the same, above a config regenerated from the resolved mapping (its comments are gone)"""

_KEY_LINE = re.compile(r"^(?P<indent> *)(?P<key>[A-Za-z_][\w-]*)[ \t]*:(?P<rest>.*)$")


def format_number(value: float) -> str:
    """Six significant digits, always a YAML float (``4.0``, ``1.0e-05``: PyYAML reads
    ``1e-05`` as a string)."""
    if not math.isfinite(value):
        raise ValueError(f"not a finite number: {value!r}")
    text = f"{value:.6g}"
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return f"{mantissa}e{exponent}" if exponent else mantissa


def format_value(value: Value) -> str:
    if isinstance(value, str):
        return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
    if isinstance(value, int | float):
        return format_number(float(value))
    return "[" + ", ".join(format_number(float(v)) for v in value) + "]"


def _split_comment(rest: str) -> tuple[str, str]:
    """``(value, comment)`` of what follows ``key:`` (comment with its leading spaces): a
    ``#`` after whitespace, outside quotes, starts a comment."""
    quote = ""
    for i, ch in enumerate(rest):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or rest[i - 1] in " \t"):
            value = rest[:i].rstrip()
            return value, rest[len(value) :]
    return rest.rstrip(), ""


def edit_lines(text: str, values: Mapping[Path_, Value]) -> tuple[str, set[Path_]]:
    """``text`` with each block-mapping line at a path of ``values`` given that value (its
    comment kept), and the paths found. Lines inside a block scalar or a list are skipped."""
    out: list[str] = []
    stack: list[tuple[int, str]] = []
    found: set[Path_] = set()
    block_indent: int | None = None  # inside a `|` or `>` scalar deeper than this
    for line in text.splitlines(keepends=True):
        body = line.rstrip("\r\n")
        ending = line[len(body) :]
        stripped = body.strip()
        indent = len(body) - len(body.lstrip(" "))
        if block_indent is not None:
            if stripped and indent <= block_indent:
                block_indent = None
            else:
                out.append(line)
                continue
        match = _KEY_LINE.match(body)
        if not stripped or stripped.startswith("#") or match is None:
            out.append(line)
            continue
        while stack and stack[-1][0] >= indent:
            stack.pop()
        key = match["key"]
        path = (*(k for _, k in stack), key)
        stack.append((indent, key))
        value_text, comment = _split_comment(match["rest"])
        if value_text.strip()[:1] in ("|", ">"):
            block_indent = indent
        if path in values and value_text.strip():
            new = format_value(values[path])
            old = value_text.strip()
            # keep the comment's column where the new value leaves room for it
            pad = max(0, len(old) - len(new)) if comment else 0
            out.append(f"{body[:indent]}{key}: {new}{' ' * pad}{comment}{ending}")
            found.add(path)
        else:
            out.append(line)
    return "".join(out), found


def _without_header(text: str) -> str:
    """``text`` less the header of an earlier :func:`write_config` (the comments above its
    :data:`HEADER_END` line, when the file starts with comments that end so)."""
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if not line.startswith("#"):
            break
        if line.rstrip("\r\n") in (HEADER_END, HEADER_END_REGENERATED):
            return "".join(lines[i + 1 :])
    return text


def _set(mapping: dict[str, Any], path: Path_, value: Value) -> None:
    node = mapping
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value if isinstance(value, int | float | str) else list(value)


def _normalise(value: Any) -> Any:
    """Floats as written (six digits), so a parsed file compares with the intended one."""
    if isinstance(value, float):
        return float(format_number(value))
    if isinstance(value, list):
        return [_normalise(v) for v in value]
    if isinstance(value, dict):
        return {k: _normalise(v) for k, v in value.items()}
    return value


@dataclass(frozen=True)
class Written:
    path: Path
    how: Literal["edited", "regenerated"]
    """edited: the input's lines with the values replaced; regenerated: the resolved mapping"""


def moved_extends(source: Path, parent: object, out: Path) -> str | None:
    """``source``'s ``extends:`` as a config written to ``out`` must say it: a file beside
    ``source``, relative to ``out``'s folder; None to keep it as it is (none, or a name that
    resolves to a shipped config from any folder: :func:`~mavdq.config.loader.resolve_path`)."""
    if not isinstance(parent, str) or not (source.parent / parent).is_file():
        return None  # the loader takes a file beside it first, then a shipped config
    return os.path.relpath((source.parent / parent).resolve(), out.resolve().parent)


def write_config(
    source: Path,
    out: Path,
    values: Mapping[Path_, Value],
    header: Sequence[str],
) -> Written:
    """Write ``source`` with ``values`` (path → number, vector or string) to ``out``.

    ``header``: comment lines (without ``#``) put on top, saying where the numbers came
    from, in place of an earlier tune's. An ``extends:`` path of a file beside ``source``
    is rewritten relative to ``out``'s folder; one that names a shipped config is kept, as
    it resolves from any folder (:func:`~mavdq.config.loader.read_config_mapping`).
    """
    text = _without_header(source.read_text(encoding="utf-8"))
    raw = read_yaml_mapping(source)
    values = dict(values)
    moved = moved_extends(source, raw.get("extends"), out)
    if moved is not None:
        values[("extends",)] = moved
    edited, found = edit_lines(text, values)
    expected = dict(raw)
    for path, value in values.items():
        _set(expected, path, value)
    comment = "".join(f"# {line}\n".replace("# \n", "#\n") for line in header)
    if found == set(values):
        try:
            parsed = parse_yaml(edited)
        except yaml.YAMLError:
            parsed = None
        if _normalise(parsed) == _normalise(expected):
            out.write_text(comment + HEADER_END + "\n" + edited, encoding="utf-8")
            return Written(out, "edited")
    resolved = read_config_mapping(source)
    for path, value in values.items():
        if path != ("extends",):
            _set(resolved, path, value)
    dumped = yaml.safe_dump(
        _normalise(resolved),
        sort_keys=False,
        allow_unicode=True,
        width=100,
        default_flow_style=None,
    )
    note = (
        "# Regenerated from the resolved config (extends: merged), as its gains were not each\n"
        "# on a line of their own: the input's comments are not kept.\n"
    )
    out.write_text(comment + note + HEADER_END_REGENERATED + "\n" + dumped, encoding="utf-8")
    return Written(out, "regenerated")
