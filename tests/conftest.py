"""Shared fixtures: the shipped configs, and a way to write a mutated copy of one; the
hypothesis budget of the property and fuzz tests; the ``realtime`` marker."""

from __future__ import annotations

import os

from mavdq.cli import use_single_thread_blas

# numpy's BLAS threads as `mavdq` runs them, set before anything below loads numpy: in
# this process, in every worker and in every subprocess a test starts.
use_single_thread_blas()

import signal

# The tests send Ctrl-C as an operator would, to this process and to the `mavdq` processes
# they start. A suite started in the background of a script inherits SIGINT ignored, which
# mavdq honours (a background job keeps its SIGINT ignored: tests/service/test_signals.py);
# here it is Python's own handler again, which every subprocess then gets as the default.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, settings

from mavdq.config import ControllerConfig, load_controller_config

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"

# Hypothesis budget for the property and fuzz tests: small by default (each file well under
# 30 s), larger with ``MAVDQ_FUZZ_EXAMPLES=N`` for a long fuzzing run.
settings.register_profile(
    "mavdq-safety",
    max_examples=int(os.environ.get("MAVDQ_FUZZ_EXAMPLES", "150")),
    # A hang guard, not a speed target: one example runs in milliseconds.
    deadline=5000,
    derandomize=os.environ.get("MAVDQ_FUZZ_EXAMPLES") is None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

REALTIME = "realtime: runs on the wall clock (sockets in real time, sleeps, subprocesses)"

# Wall-clock tests in files that carry no marks of their own, by file name (so the rule
# follows a file that moves to another folder): "*" for every test of the file.
REALTIME_BY_FILE: dict[str, tuple[str, ...]] = {
    "test_fly_cli.py": ("*",),  # `mavdq fly` as a subprocess
    "test_sim_cli.py": (  # `mavdq sim` as a subprocess
        "test_ardupilot_sim_serves_tcp_and_stops_cleanly",
        "test_px4_sim_sends_to_the_given_udp_port",
    ),
    "test_preflight_cli.py": (  # `mavdq sim` and `mavdq preflight` as subprocesses
        "test_px4_mock_is_all_go",
        "test_px4_mock_json",
        "test_px4_parameters_mavdq_needs_are_no_go_with_their_fix",
        "test_a_warning_alone_exits_0_in_the_table_and_in_json",
        "test_ardupilot_guided_params_no_go_until_set",
        "test_rates_the_autopilot_cannot_give_are_a_no_go",
        "test_serial_link_too_slow_for_the_loop",
        "test_no_autopilot_exits_2_with_one_line",
    ),
}


def pytest_configure(config: pytest.Config) -> None:
    markers = config.getini("markers")
    if not any(line.startswith("realtime:") for line in markers):
        config.addinivalue_line("markers", REALTIME)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        names = REALTIME_BY_FILE.get(item.path.name, ())
        if "*" in names or getattr(item, "originalname", item.name) in names:
            item.add_marker(pytest.mark.realtime)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def x650() -> ControllerConfig:
    return load_controller_config(CONFIGS / "x650.yaml")


@pytest.fixture(scope="session")
def paper() -> ControllerConfig:
    return load_controller_config(CONFIGS / "paper-table1.yaml")


@pytest.fixture
def mutated_config(tmp_path: Path) -> Callable[[str, Callable[[dict[str, Any]], None]], Path]:
    """Write ``configs/<name>`` to tmp_path after ``mutate(data)`` changed it."""

    def make(name: str, mutate: Callable[[dict[str, Any]], None]) -> Path:
        data = copy.deepcopy(yaml.safe_load((CONFIGS / name).read_text()))
        mutate(data)
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data))
        return path

    return make
