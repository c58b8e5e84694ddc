"""docker/: what can be checked without a Docker engine.

The compose files parse, every build context, Dockerfile and bind-mounted path they name
exists, the ports match the CLI defaults (``mavdq sim`` and the SITLs), the parameters
mavdq needs are set, and the mavdq image installs the README's way (or says why not)
and runs as a non-root user.
"""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path
from typing import Any

import pytest
import yaml

from mavdq.link.connection import TcpSpec, UdpSpec, parse_connection
from mavdq.link.settings import load_link_settings
from mavdq.sim.server import DEFAULT_URLS

REPO = Path(__file__).resolve().parents[2]
DOCKER = REPO / "docker"
COMPOSE_FILES = {"px4": DOCKER / "compose.px4.yaml", "ardupilot": DOCKER / "compose.ardupilot.yaml"}
_INTERPOLATION = re.compile(r"\$\{(\w+)(?::?-([^}]*))?\}")


def _interpolate(value: Any) -> Any:
    """Compose's ``${VAR:-default}`` with every variable unset, as on a fresh machine."""
    if isinstance(value, str):
        return _INTERPOLATION.sub(lambda m: m.group(2) or "", value)
    if isinstance(value, list):
        return [_interpolate(v) for v in value]
    if isinstance(value, dict):
        return {k: _interpolate(v) for k, v in value.items()}
    return value


def _compose(flavour: str) -> dict[str, Any]:
    data = yaml.safe_load(COMPOSE_FILES[flavour].read_text())
    assert isinstance(data, dict) and isinstance(data.get("services"), dict)
    return _interpolate(data)


def _connect_url(service: dict[str, Any]) -> str:
    command = service["command"]
    return command[command.index("--connect") + 1]


@pytest.mark.parametrize("flavour", sorted(COMPOSE_FILES))
def test_named_paths_exist(flavour: str) -> None:
    compose = _compose(flavour)
    base = COMPOSE_FILES[flavour].parent
    named = 0
    for name, service in compose["services"].items():
        build = service.get("build")
        if build is not None:
            context = (base / build["context"]).resolve()
            assert context.is_dir(), f"{name}: build.context {context}"
            assert (context / build["dockerfile"]).is_file(), f"{name}: dockerfile"
            named += 2
        for volume in service.get("volumes", []):
            source = volume.split(":", 1)[0]
            if source.startswith((".", "/")):  # a bind mount, not a named volume
                path = (base / source).resolve()
                assert path.exists(), f"{name}: volume {source} -> {path}"
                named += 1
            else:
                assert source in compose.get("volumes", {}), f"{name}: undeclared volume {source}"
    assert named >= 4


@pytest.mark.parametrize("flavour", sorted(COMPOSE_FILES))
def test_mavdq_service_connects_where_the_cli_defaults_point(flavour: str) -> None:
    compose = _compose(flavour)
    mavdq = compose["services"]["mavdq"]
    sitl_name = "px4" if flavour == "px4" else "ardupilot"
    assert mavdq["network_mode"] == f"service:{sitl_name}"
    assert mavdq["build"]["dockerfile"] == "docker/Dockerfile"
    spec = parse_connection(_connect_url(mavdq))
    default = parse_connection(DEFAULT_URLS[flavour].replace("udpout:", "udpin:"))
    assert spec.port == default.port
    if flavour == "px4":
        assert isinstance(spec, UdpSpec) and spec.mode == "udpin" and spec.port == 14540
    else:
        assert isinstance(spec, TcpSpec) and spec.host == "127.0.0.1" and spec.port == 5760


def test_px4_sends_offboard_to_mavdq_and_sets_its_parameters() -> None:
    px4 = _compose("px4")["services"]["px4"]
    assert px4["image"].startswith("jonasvautherin/px4-gazebo-headless:")
    # entrypoint.sh [HOST_API]: the one argument is where the 14540 link goes; mavdq shares
    # the network namespace, so that must be the loopback address.
    assert px4["command"] == ["127.0.0.1"]
    params = dict(p.split("=", 1) for p in px4["environment"]["PX4_MAVDQ_PARAMS"].split())
    assert float(params["COM_OF_LOSS_T"]) > 0
    assert "COM_RCL_EXCEPT" not in params  # PX4's default: no RC on SITL needs nothing
    low, high = (
        yaml.safe_load((REPO / "configs/x650.yaml").read_text())["link"]["px4"][k]
        for k in ("offboard_loss_timeout_min_s", "offboard_loss_timeout_max_s")
    )
    assert low <= float(params["COM_OF_LOSS_T"]) <= high  # what preflight will accept
    assert px4["stdin_open"] is True and px4["tty"] is True
    script = DOCKER / px4["entrypoint"][0].replace("/mavdq/", "px4/")
    assert script.is_file() and os.access(script, os.X_OK)
    text = script.read_text()
    assert text.startswith("#!/bin/bash")
    assert '/root/entrypoint.sh "$@"' in text and 'px4-param" set' in text
    assert "PX4_MAVDQ_PARAMS" in text


def test_ardupilot_ports_and_guid_options() -> None:
    ardupilot = _compose("ardupilot")["services"]["ardupilot"]
    published = {p.split(":")[0] for p in ardupilot["ports"]}
    assert "5760" in published
    entry = ardupilot["entrypoint"]
    assert entry[0].endswith("sim_vehicle.py")
    assert "--no-mavproxy" in entry and "--vehicle=ArduCopter" in entry
    assert any(arg.endswith(":14550") and "udpclient:" in arg for arg in entry)
    param_file = next(a.split("=", 1)[1] for a in entry if a.startswith("--add-param-file="))
    mounts = dict(reversed(v.split(":")[:2]) for v in ardupilot["volumes"])
    source = (DOCKER / mounts[param_file]).resolve()
    values = {}
    for line in source.read_text().splitlines():
        fields = line.split("#", 1)[0].split()
        if fields:
            values[fields[0]] = float(fields[1])
    assert int(values["GUID_OPTIONS"]) & 8  # thrust is thrust
    bounds = load_link_settings(REPO / "configs/x650.yaml").ardupilot
    assert bounds.guided_timeout_min_s <= values["GUID_TIMEOUT"] <= bounds.guided_timeout_max_s


def _readme_install_command() -> list[str]:
    text = (REPO / "README.md").read_text()
    match = re.search(r"^pip install [^#\n]+", text, re.MULTILINE)
    assert match, "README has no pip install line"
    return shlex.split(match.group(0))


def _dockerfile_runs() -> list[str]:
    lines = (DOCKER / "Dockerfile").read_text().splitlines()
    return [line[4:].strip() for line in lines if line.startswith("RUN ")]


def test_image_installs_the_package_as_the_readme_does_or_says_why_not() -> None:
    readme = _readme_install_command()
    install = next(run for run in _dockerfile_runs() if "pip install" in run)
    ours = shlex.split(install.split("&&")[0])
    assert ours[:2] == ["pip", "install"]
    if ours == readme:
        return
    # The documented difference: the same package (the repository root), non-editable,
    # without the dev extra; docker/README.md and the Dockerfile say so.
    assert ours == ["pip", "install", "."], ours
    assert readme[-1].split("[")[0] == "."  # the README installs the repository root too
    assert "-e" in readme
    docs = (DOCKER / "README.md").read_text()
    assert "pip install ." in docs and "non-editable" in docs and readme[-1] in docs
    assert "pip install -e '.[dev]'" in (DOCKER / "Dockerfile").read_text()


def test_image_runs_as_a_non_root_user() -> None:
    lines = [line.strip() for line in (DOCKER / "Dockerfile").read_text().splitlines()]
    users = [line.split()[1] for line in lines if line.startswith("USER ")]
    assert users, "no USER line"
    assert users[-1] not in ("root", "0")
    assert any(re.match(rf"RUN useradd .*\b{users[-1]}$", line) for line in lines)
    # The image copies the sources it installs, and the configs and missions it flies.
    copied = " ".join(line for line in lines if line.startswith("COPY "))
    for path in ("pyproject.toml", "setup.py", "src", "configs", "missions"):
        assert path in copied and (REPO / path).exists()
    ignore = (DOCKER / "Dockerfile.dockerignore").read_text().split()
    for path in ("src/", "configs/", "missions/", "pyproject.toml", "setup.py", "README.md"):
        assert f"!{path}" in ignore
