"""A complete config with the identified model numbers: the input config's text with its
``model:`` values replaced, the fits and their intervals as comments on top. The gains
``K_i`` and filters ``f_i`` stay those of the input (``mavdq tune`` redesigns them), so
the result must still load and have Hurwitz ``A_iH``; the caller checks that."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import yaml

from mavdq.config.loader import parse_yaml, read_config_mapping, read_yaml_mapping
from mavdq.identify.fit import ChannelFit
from mavdq.tune.write import edit_lines, moved_extends

ModelValues = dict[str, dict[str, float]]
"""channel -> model key -> new value (``tau``, ``b1``, ``hover_thrust``, ``delay_s``)"""


def model_values(fits: dict[str, ChannelFit]) -> ModelValues:
    """The config numbers the accepted fits give: ``tau`` and ``delay_s`` of x, y, yaw,
    ``b1`` of x, y, ``hover_thrust`` and ``delay_s`` of z (``b_z = g / hover_thrust`` in the
    config's form). ``delay_s`` is what ``mavdq tune``'s delay-margin rule multiplies."""
    values: ModelValues = {}
    for ch in ("x", "y", "yaw"):
        fit = fits.get(ch)
        if fit is not None and fit.accepted:
            values.setdefault(ch, {})["tau"] = round(fit.param("tau").value, 4)
            values[ch]["delay_s"] = round(fit.delay_s, 4)
    for ch in ("x", "y"):
        fit = fits.get(f"{ch}-b1")
        if fit is not None and fit.accepted:
            values.setdefault(ch, {})["b1"] = round(fit.param("b1").value, 3)
    z = fits.get("z")
    if z is not None and z.accepted:
        values["z"] = {
            "hover_thrust": round(z.param("hover_thrust").value, 4),
            "delay_s": round(z.delay_s, 4),
        }
    return values


def header(fits: dict[str, ChannelFit], source: str, base: Path) -> str:
    lines = [
        f"# Identified by `mavdq identify` from {source}",
        f"# (models replaced in {base}; gains K and filters f are the input's: `mavdq tune`",
        "#  redesigns them). Fits: first 70 % of the airborne samples, VAF on the last 30 %.",
    ]
    for fit in fits.values():
        lines.append(f"#   {fit.form}")
        lines.append(f"#     {fit.summary()}")
    return "\n".join(lines) + "\n"


def _replace_in_text(text: str, values: ModelValues) -> str | None:
    """``text`` with each channel's ``model: {...}`` values replaced, or None when the
    file does not spell them out that way (an ``extends:`` variant)."""
    lines = text.splitlines(keepends=True)
    try:
        start = next(i for i, line in enumerate(lines) if line.rstrip() == "channels:")
    except StopIteration:
        return None
    current: str | None = None
    done: set[str] = set()
    for i in range(start + 1, len(lines)):
        line = lines[i]
        if line.strip() and not line.startswith(" ") and not line.startswith("#"):
            break  # the next top-level key
        m = re.match(r"^  (\w+):", line)
        if m:  # a channel's own line (with a comment, or a flow mapping: then no model line)
            current = m.group(1) if re.match(r"^  \w+:\s*(#.*)?$", line) else None
            continue
        if current in values and re.match(r"^\s+model:\s*\{", line):
            for key, value in values[current].items():
                pattern = rf"(\b{key}:\s*)[^,}}]+"
                line, count = re.subn(pattern, rf"\g<1>{value:g}", line)
                if count == 0:  # a key the file does not have yet (delay_s): add it
                    line, count = re.subn(r"\s*\}", f", {key}: {value:g}}}", line, count=1)
                if count != 1:
                    return None
            lines[i] = line
            done.add(current)
    return "".join(lines) if done == set(values) else None


def config_text(base: Path, values: ModelValues, comments: str, out: Path) -> str:
    """The new config for ``out``: ``base``'s own text with the values replaced where it
    spells the models out (and checked: parsed again, it must be ``base`` with exactly
    those values changed), else its resolved mapping (``extends:`` merged) written out
    in full. An ``extends:`` path of a file beside ``base`` is rewritten relative to
    ``out``'s folder; one naming a shipped config is kept (it resolves from any folder)."""
    text = base.read_text(encoding="utf-8")
    raw = read_yaml_mapping(base)
    expected = copy.deepcopy(raw)
    moved = moved_extends(base, raw.get("extends"), out)
    if moved is not None:
        expected["extends"] = moved
        text, found = edit_lines(text, {("extends",): moved})
        if found != {("extends",)}:
            text = ""  # not on a line of its own: regenerate
    replaced = _replace_in_text(text, values) if text else None
    if replaced is not None:
        try:
            for ch, new in values.items():
                expected["channels"][ch]["model"].update(new)
            if parse_yaml(replaced) == expected:
                return comments + replaced
        except (KeyError, TypeError, AttributeError, yaml.YAMLError):
            pass  # the models are not spelled out as the text seemed to say
    data: dict[str, Any] = read_config_mapping(base)
    for ch, new in values.items():
        data["channels"][ch]["model"].update(new)
    return comments + yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
