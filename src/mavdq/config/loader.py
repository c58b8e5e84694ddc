"""Load and validate ``configs/*.yaml``; every failure is one line a pilot can act on.

``configs/x650.yaml: channels.x.K: expected 4 numbers [k1 k2 k3 k4 for e_1..e_4], got 3``

Also where a named file is found (:func:`resolve_path`), for configs and missions alike.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

import numpy as np
import yaml
from pydantic import BaseModel, Field, TypeAdapter, ValidationError

from mavdq.config.schema import ControllerConfig, RateControllerConfig, TorqueControllerConfig
from mavdq.errors import ConfigError

_LEVELS: dict[str, type[BaseModel]] = {
    "rate": RateControllerConfig,
    "torque": TorqueControllerConfig,
}
_ADAPTER: TypeAdapter[ControllerConfig] = TypeAdapter(
    Annotated[ControllerConfig, Field(discriminator="input")]
)


SHIPPED_KINDS = ("configs", "missions")
"""the top-level folders shipped with mavdq, inside the package as ``mavdq/data/<kind>/``"""


def shipped_folder(kind: str) -> Path | None:
    """The shipped ``configs/`` or ``missions/``: the copy a wheel carries in the package
    (setup.py puts it there at build time), else the checkout's own top-level folder (an
    editable install, where the package is the source tree)."""
    packaged = importlib.resources.files("mavdq") / "data" / kind
    if isinstance(packaged, Path) and packaged.is_dir():
        return packaged
    checkout = Path(__file__).resolve().parents[3]
    if (checkout / "pyproject.toml").is_file() and (checkout / kind).is_dir():
        return checkout / kind
    return None


def shipped_names(kind: str) -> list[str]:
    folder = shipped_folder(kind)
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder is not None else []


def resolve_path(path: str | Path, kind: str = "configs", *, beside: Path | None = None) -> Path:
    """The file a user, a mission or a default names, found the one way every loader shares.

    In order: an existing file as given (``beside``: relative to that folder, as a mission's
    ``config:`` is to the mission file); for a bare name (``x650``, ``hover.yaml``: a shipped
    file of ``kind``) or a ``configs/NAME.yaml`` / ``../configs/NAME.yaml`` path, the shipped
    file of that name, so defaults, shipped missions and copies of them work from any folder
    and from an installed wheel; else the path as given, for the loader's "no such file".
    A bare name that is neither is that one-line error here, listing the shipped names.
    """
    given = Path(path)
    here = beside / given if beside is not None and not given.is_absolute() else given
    if beside is not None:
        here = here.resolve()
    if here.is_file():  # a folder of that name (a user's ``hover/``) is no such file
        return here
    bare = not given.is_absolute() and given.parent == Path(".")
    shaped = [k for k in SHIPPED_KINDS if given.parent in (Path(k), Path("..", k))]
    if bare or shaped:
        kind = shaped[0] if shaped else kind
        name = given.name if given.suffix == ".yaml" else f"{given.name}.yaml"
        folder = shipped_folder(kind)
        if folder is not None and (folder / name).is_file():
            return folder / name
        if bare:
            names = ", ".join(shipped_names(kind)) or "none found"
            what = "is a folder" if here.is_dir() else "no such file"
            raise ConfigError(
                f"{here}: {what}, nor a shipped {kind.removesuffix('s')} of that name "
                f"(shipped: {names})"
            )
    return here


_LIBYAML_LOADER: type[yaml.CSafeLoader] | None = getattr(yaml, "CSafeLoader", None)
"""PyYAML's safe loader on libyaml, where its wheel has it (it falls back without)"""


def parse_yaml(text: str) -> Any:
    """``yaml.safe_load(text)``, parsed by libyaml where PyYAML has it: a config in 3 ms
    instead of 26, every command and every flight of a campaign reading two or three.
    Both build the document with the same safe constructor. A document libyaml refuses
    is parsed again in Python, which raises the error: its messages name what is wrong
    (``found character '\\t' that cannot start any token``, libyaml's leave it out)."""
    if _LIBYAML_LOADER is not None:
        try:
            return yaml.load(text, Loader=_LIBYAML_LOADER)  # CSafeLoader: safe constructor
        except yaml.YAMLError:
            pass
    return yaml.safe_load(text)


def read_yaml_mapping(
    path: str | Path, expected: str = "a mapping of keys at the top level"
) -> dict[str, Any]:
    """The YAML file as a mapping, or a one-line :class:`ConfigError` (``expected`` says
    what its top level must be)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not a text file (byte {exc.start} is not UTF-8); expected YAML"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        data = parse_yaml(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise ConfigError(f"{path}: {where}invalid YAML: {exc.problem}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: invalid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected {expected}")
    return data


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models an annotation can hold (through Annotated, unions, lists)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in get_args(annotation):
        found.extend(_models_in(arg))
    return found


def _tag(model: type[BaseModel]) -> str | None:
    """The discriminator value of a union member: its one single-valued Literal field."""
    for field in model.model_fields.values():
        args = get_args(field.annotation)
        if get_origin(field.annotation) is Literal and len(args) == 1:
            return str(args[0])
    return None


def _resolve(
    root: type[BaseModel], loc: tuple[Any, ...]
) -> tuple[list[Any], list[type[BaseModel]]]:
    """``loc`` without the union tags pydantic inserts (``phases.0.hover.x`` → ``phases.0.x``),
    and the models that may sit at its end."""
    clean: list[Any] = []
    models = [root]
    for part in loc:
        if isinstance(part, int):
            clean.append(part)  # a list index: the same models hold each item
            continue
        if len(models) > 1 and not any(part in m.model_fields for m in models):
            tagged = [m for m in models if _tag(m) == part]
            if tagged:
                models = tagged
                continue
        clean.append(part)
        owner = next((m for m in models if part in m.model_fields), None)
        models = _models_in(owner.model_fields[part].annotation) if owner is not None else []
    return clean, models


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def format_validation_error(
    path: str | Path, exc: ValidationError, root: type[BaseModel] | None
) -> str:
    """The first error of ``exc`` as ``file: dotted.key: what was expected, got what``."""
    errors = exc.errors(include_url=False)
    first = errors[0]
    loc = tuple(first["loc"])
    if root is not None and loc and loc[0] in _LEVELS:
        loc = loc[1:]  # the union tag pydantic prepends
    parts, models = _resolve(root, loc) if root is not None else (list(loc), [])
    key = ".".join(str(part) for part in parts) or "(top level)"
    kind = first["type"]
    more = f" (+{len(errors) - 1} more)" if len(errors) > 1 else ""
    ctx = first.get("ctx") or {}
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        tag = str(ctx.get("discriminator", "?")).strip("'")
        tags = ", ".join(repr(t) for m in models if (t := _tag(m)) is not None)
        if kind == "union_tag_not_found":
            return f"{path}: {key}.{tag}: missing required key; expected one of {tags}{more}"
        return f"{path}: {key}.{tag}: expected one of {tags}, got {_short(ctx.get('tag'))}{more}"
    if kind in ("missing", "extra_forbidden"):
        _, owners = _resolve(root, loc[:-1]) if root is not None else ([], [])
        owner = owners[0] if len(owners) == 1 else None
        if kind == "missing":
            field = owner.model_fields.get(str(loc[-1])) if owner else None
            hint = f" ({field.description})" if field is not None and field.description else ""
            return f"{path}: {key}: missing required key{hint}{more}"
        allowed = ", ".join(owner.model_fields) if owner else "?"
        return f"{path}: {key}: unknown key; expected one of: {allowed}{more}"
    expected = _EXPECTED.get(kind)
    if expected is not None:
        message = expected.format(**ctx)
    else:
        message = str(first["msg"]).removeprefix("Value error, ")
    if kind == "value_error":
        return f"{path}: {key}: {message}{more}"
    return f"{path}: {key}: {message}, got {_short(first.get('input'))}{more}"


_EXPECTED = {
    "greater_than": "expected a number > {gt}",
    "greater_than_equal": "expected a number >= {ge}",
    "less_than": "expected a number < {lt}",
    "less_than_equal": "expected a number <= {le}",
    "float_type": "expected a number",
    "float_parsing": "expected a number",
    "int_type": "expected a whole number",
    "bool_type": "expected true or false",
    "bool_parsing": "expected true or false",
    "list_type": "expected a list",
    "string_type": "expected a string",
    "dict_type": "expected a mapping of keys",
    "model_type": "expected a mapping of keys",
    "model_attributes_type": "expected a mapping of keys",
    "literal_error": "expected {expected}",
    "finite_number": "expected a finite number",
    "too_short": "expected at least {min_length} item(s)",
    "too_long": "expected at most {max_length} item(s)",
    "int_from_float": "expected a whole number",
    "int_parsing": "expected a whole number",
}


def _check_hurwitz(path: str | Path, config: ControllerConfig) -> None:
    # Imported here: the model layer imports the schema, not the other way round.
    from mavdq.model.channel_model import CHANNELS, channel_models

    models = channel_models(config)
    for ch in CHANNELS:
        model = models[ch]
        gains = np.asarray(getattr(config.channels, ch).K, dtype=float).reshape(1, -1)
        poles = np.linalg.eigvals(model.A() - model.B() @ gains)
        if not np.all(poles.real < 0.0):
            shown = ", ".join(f"{p.real:.3g}{p.imag:+.3g}j" for p in poles)
            raise ConfigError(
                f"{path}: channels.{ch}.K: A_{ch}H = A_{ch} - B_{ch} K_{ch} is not Hurwitz "
                f"(poles {shown}); expected gains that put every pole in the left half-plane"
            )


def _check_hover_thrust(path: str | Path, config: ControllerConfig) -> None:
    if not isinstance(config, RateControllerConfig):
        return
    hover, limits = config.channels.z.model.hover_thrust, config.limits
    if not limits.thrust_min < hover < limits.thrust_max:
        raise ConfigError(
            f"{path}: channels.z.model.hover_thrust: {hover:g} is outside limits.thrust_min "
            f"{limits.thrust_min:g} .. limits.thrust_max {limits.thrust_max:g}; expected a "
            "hover thrust the limits leave room around"
        )


def deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """``override`` laid over ``base``, nested mappings merged key by key."""
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def read_config_mapping(path: str | Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The config's mapping with ``extends: OTHER.yaml`` resolved (beside the file, else
    a shipped config of that name, as :func:`resolve_path` finds one): a variant states
    only what differs, so each fact stays in one file, and a copy of a shipped variant, or
    a user's ``extends: x650.yaml``, works from any folder."""
    path = Path(path)
    data = read_yaml_mapping(path)
    parent = data.pop("extends", None)
    if parent is None:
        return data
    if not isinstance(parent, str) or not parent.strip():
        raise ConfigError(f"{path}: extends: expected a config file name, got {_short(parent)}")
    # Said for this file, not by the read below: in a chain of extends, this is the one to fix.
    try:
        parent_path = resolve_path(parent, "configs", beside=path.parent).resolve()
    except ConfigError as exc:  # a bare name that is no shipped config either
        raise ConfigError(f"{path}: extends: {exc}") from None
    if parent_path.is_dir():
        raise ConfigError(f"{path}: extends: {parent_path} is a folder; expected a config file")
    if not parent_path.is_file():
        raise ConfigError(
            f"{path}: extends: {parent_path}: no such file (a path is taken relative to "
            f"{path.parent})"
        )
    if parent_path in _seen:
        raise ConfigError(
            f"{path}: extends: {parent} leads back to {path.name} (a loop of extends): "
            "one of them must not extend the other"
        )
    return deep_merge(read_config_mapping(parent_path, (*_seen, path.resolve())), data)


_OTHER_KINDS = (
    ("phases", "a mission (mavdq fly MISSION)"),
    ("plant", "the mock's plant and scenarios (mavdq sim --config)"),
    ("preflight", "preflight settings (mavdq preflight --preflight-config)"),
    ("common", "the mock autopilot's settings (mavdq sim --autopilot-config)"),
)


def _other_kind(data: dict[str, Any]) -> str:
    """What a file that is no controller config looks like instead, for its error."""
    for key, kind in _OTHER_KINDS:
        if key in data:
            return f"; this is {kind}, not a controller config"
    return ""


def load_controller_config(path: str | Path) -> ControllerConfig:
    """Parse, validate and check a controller config (DESIGN §5)."""
    data = read_config_mapping(path)
    level = data.get("input")
    if level not in _LEVELS:
        raise ConfigError(
            f"{path}: input: expected 'rate' or 'torque' (DESIGN §2), got {_short(level)}"
            if "input" in data
            else f"{path}: input: missing required key; expected 'rate' or 'torque'"
            + _other_kind(data)
        )
    try:
        config = _ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(path, exc, _LEVELS[level])) from None
    _check_hover_thrust(path, config)
    _check_hurwitz(path, config)
    return config
