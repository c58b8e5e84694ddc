"""Fixtures: mock autopilots as subprocesses, stopped in each fixture's finalizer."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from preflight_helpers import Sim, mock_config, start_sim, stop_sim

SimFactory = Callable[..., Sim]


@pytest.fixture
def sim(tmp_path: Path) -> Iterator[SimFactory]:
    """``sim(flavour, config=None, *sim_args)`` starts a mock; all are stopped after the test."""
    started: list[Sim] = []

    def make(flavour: str, config: dict[str, Any] | None = None, *sim_args: str) -> Sim:
        config = config if config is not None else mock_config()
        s = start_sim(flavour, config, tmp_path, sim_args)
        started.append(s)
        return s

    yield make
    for s in started:
        stop_sim(s.proc)


@pytest.fixture(scope="module")
def px4_sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sim]:
    """One PX4-flavour mock shared by the tests of a module that do not change it."""
    s = start_sim("px4", mock_config(), tmp_path_factory.mktemp("px4"))
    yield s
    stop_sim(s.proc)
