"""Preflight and short hovers in lockstep on the built-in PX4 mock, over a lossy link.

The link is :class:`~mavdq.sim.faults.FaultyLink` around the mock's in-process
transport: the same fault model as the UDP relay, on the mock's virtual clock, so a
flight costs well under a second. ``preflight_lockstep`` runs the checks ``mavdq
preflight`` runs (:func:`~mavdq.preflight.run_checks`) over it; ``fly_lockstep`` flies
the whole ``mavdq fly`` sequence (:func:`~mavdq.service.runner.fly`), preflight included.
Shared by the lossy-link and RC-loss tests and ``benchmarks/bench_lossy_links.py``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TypeVar

import yaml

from mavdq.config import load_controller_config
from mavdq.config.schema import ControllerConfig
from mavdq.errors import UserError
from mavdq.link import MavlinkEndpoint, profile_for
from mavdq.link.profiles import AutopilotProfile
from mavdq.link.transport import Transport
from mavdq.mission import load_mission
from mavdq.mission.loader import mission_config_path
from mavdq.preflight import CheckResult, load_preflight_settings, run_checks
from mavdq.service.flight import FlightOutcome, FlightPlan
from mavdq.service.lockstep import LockstepTransport, VirtualTimeEventLoop
from mavdq.service.runner import LinkChoice, fly
from mavdq.sim.autopilot import Flavour, build_autopilot
from mavdq.sim.faults import FaultModel, FaultProfile, FaultyLink, message_id
from mavdq.sim.lockstep import LockstepMock
from short_missions import hover_mission, write_mission

REPO = Path(__file__).resolve().parents[1]
X650 = REPO / "configs" / "x650.yaml"
MOCK_AUTOPILOT = REPO / "configs" / "mock-autopilot.yaml"
LOSS_LEVELS = (0.2, 0.3)
T = TypeVar("T")


def lossy(loss: float) -> FaultProfile:
    """``loss`` each way, plus 5 % duplication and 5 % reordering."""
    return FaultProfile(loss=loss, duplicate=0.05, reorder=0.05)


def faulty(loss: float, seed: int) -> FaultModel:
    model = FaultModel(seed)
    model.set_profile(lossy(loss))
    return model


def write_mock_config(
    tmp_path: Path,
    flavour: str = "px4",
    *,
    renamed: dict[str, str] | None = None,
    added: dict[str, tuple[str, float]] | None = None,
    **section: Any,
) -> Path:
    """configs/mock-autopilot.yaml with keys of its ``flavour`` section replaced
    (``params={"NAME": value}`` for parameter values); ``renamed`` parameters under new
    names in their place, ``added`` ones (``{"NAME": (type, value)}``) at the end."""
    data = yaml.safe_load(MOCK_AUTOPILOT.read_text())
    table = data[flavour]["params"]
    if renamed:
        table = {renamed.get(name, name): spec for name, spec in table.items()}
    for name, (kind, value) in (added or {}).items():
        table[name] = {"type": kind, "value": value}
    data[flavour]["params"] = table
    for name, value in section.pop("params", {}).items():
        data[flavour]["params"][name]["value"] = value
    data[flavour].update(section)
    path = tmp_path / "mock-autopilot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


class DropFirst:
    """Drops the first ``n`` packets of each message id the autopilot sends (``drops``:
    id -> n) and passes everything else: a reply lost after its ACK came, on purpose."""

    def __init__(self, inner: Transport, drops: dict[int, int]) -> None:
        self.inner = inner
        self.left = dict(drops)
        self.dropped: dict[int, int] = dict.fromkeys(drops, 0)
        self._receiver: Callable[[bytes], None] = lambda data: None
        inner.set_receiver(self._on_bytes)

    def send(self, data: bytes) -> None:
        self.inner.send(data)

    def set_receiver(self, callback: Callable[[bytes], None]) -> None:
        self._receiver = callback

    def close(self) -> None:
        self.inner.close()

    def _on_bytes(self, data: bytes) -> None:
        msg_id = message_id(data)
        if self.left.get(msg_id, 0) > 0:
            self.left[msg_id] -= 1
            self.dropped[msg_id] += 1
            return
        self._receiver(data)


def preflight_lockstep(
    loss: float,
    seed: int,
    *,
    autopilot_config: Path = MOCK_AUTOPILOT,
    wrap: Callable[[Transport], Transport] | None = None,
    flavour: Flavour = "px4",
    config: ControllerConfig | None = None,
) -> list[CheckResult]:
    """Every preflight check against the mock (PX4's unless ``flavour`` says), on its
    virtual clock, over a lossy link (or over ``wrap(transport)`` when given); ``config``
    instead of configs/x650.yaml."""
    config = load_controller_config(X650) if config is None else config
    settings = load_preflight_settings()

    async def checks(endpoint: MavlinkEndpoint, profile: AutopilotProfile) -> list[CheckResult]:
        return await run_checks(
            endpoint, profile, config, measure_s=settings.measure_s, settings=settings
        )

    if wrap is None:
        wrap = lambda transport: FaultyLink(transport, faulty(loss, seed))  # noqa: E731
    return on_lockstep_endpoint(
        checks,
        seed=seed,
        autopilot_config=autopilot_config,
        wrap=wrap,
        flavour=flavour,
        config=config,
    )


def on_lockstep_endpoint(
    body: Callable[[MavlinkEndpoint, AutopilotProfile], Awaitable[T]],
    *,
    seed: int = 0,
    autopilot_config: Path = MOCK_AUTOPILOT,
    wrap: Callable[[Transport], Transport] | None = None,
    flavour: Flavour = "px4",
    config: ControllerConfig | None = None,
) -> T:
    """``body(endpoint, profile)`` on a MavlinkEndpoint connected to the mock (PX4's unless
    ``flavour`` says), on its virtual clock, once the endpoint has its target."""
    config = load_controller_config(X650) if config is None else config
    autopilot = build_autopilot(flavour, seed=seed, autopilot_config=autopilot_config)
    transport = LockstepTransport(LockstepMock(autopilot))
    loop = VirtualTimeEventLoop(transport)

    async def run() -> T:
        link = transport if wrap is None else wrap(transport)
        endpoint = MavlinkEndpoint(link, config.link, name="lockstep mock", clock=loop.time)
        endpoint.start()
        try:
            target = await endpoint.wait_target()
            return await body(endpoint, profile_for(target.autopilot, config.link))
        finally:
            await endpoint.close()

    try:
        asyncio.set_event_loop(loop)
        return loop.run_until_complete(run())
    finally:
        asyncio.set_event_loop(None)
        loop.close()


def write_short_hover(tmp_path: Path, hover_s: float = 3.0, height_m: float = 0.6) -> Path:
    """Take-off to ``height_m`` over 2 s, then hover ``hover_s``: a flight of a few seconds."""
    mission = hover_mission(X650, name="hover_lossy", hover_s=hover_s, height_m=height_m)
    return write_mission(tmp_path, mission)


class _Quiet:
    def __init__(self) -> None:
        self.said: list[str] = []

    def status(self, text: str) -> None:
        self.said.append(text)

    def progress(self, *args: object) -> None:
        pass


@dataclass
class Flown:
    """How one lossy flight went: refused before arming (``refusal``) or flown."""

    outcome: FlightOutcome | None
    refusal: str = ""
    said: list[str] = field(default_factory=list)

    @property
    def went(self) -> bool:
        """Got past preflight (armed and flew)."""
        return self.outcome is not None

    @property
    def passed(self) -> bool:
        return self.outcome is not None and bool(self.outcome.report["passed"])


def mission_plan(mission: Path, log_dir: Path, config: Path | None = None) -> FlightPlan:
    """``mavdq fly MISSION [--config CONFIG]`` on the built-in mock as the CLI plans it:
    the mission's own config unless one is given, the flight's logs in ``log_dir``."""
    loaded = load_mission(mission)
    config = config or mission_config_path(mission, loaded)
    return FlightPlan(
        mission=loaded,
        mission_path=str(mission),
        config=load_controller_config(config),
        config_path=str(config),
        log_dir=log_dir,
        arm_allowed=True,
        builtin_mock=True,
    )


def fly_lockstep(
    mission: Path,
    loss: float,
    seed: int,
    log_dir: Path,
    *,
    set_params: bool = False,
    param_sets: tuple[tuple[str, float], ...] = (),
) -> Flown:
    """``mavdq fly MISSION`` on the PX4 mock over a lossy link; a refusal is returned.
    ``param_sets`` is ``--set-param``."""
    plan = replace(
        mission_plan(mission, log_dir, X650), set_params=set_params, param_sets=param_sets
    )
    ui = _Quiet()
    link = LinkChoice(
        url=None, mock_seed=seed, mock_link=lambda inner: FaultyLink(inner, faulty(loss, seed))
    )
    try:
        return Flown(fly(plan, link, ui), said=ui.said)
    except UserError as exc:
        return Flown(None, str(exc), ui.said)


def fly_scenario(
    mission: Path,
    scenario: str,
    log_dir: Path,
    *,
    config: ControllerConfig | None = None,
    controller: str = "paper",
    seed: int = 0,
    plant_config: Path | None = None,
    autopilot: str = "px4",
) -> dict[str, Any]:
    """``mavdq fly MISSION --scenario SCENARIO`` on the mock (PX4's unless ``autopilot``
    says; ArduPilot's with ``--set-params``, which it needs), no logs: its report.
    ``plant_config``: another plant than configs/mock-x650.yaml (a variant)."""
    plan = replace(
        mission_plan(mission, log_dir, X650),
        controller=controller,
        logs=False,
        set_params=autopilot == "ardupilot",
    )
    if config is not None:
        plan.config = config
    return fly(plan, mock_link(scenario, seed, plant_config, autopilot), _Quiet()).report


def mock_link(
    scenario: str, seed: int, plant_config: Path | None = None, autopilot: str = "px4"
) -> LinkChoice:
    """The built-in mock (PX4's by default) in ``scenario``, on ``plant_config``'s plant if
    given."""
    if plant_config is None:
        return LinkChoice(
            url=None, mock_autopilot=autopilot, mock_scenario=scenario, mock_seed=seed
        )

    def build() -> Any:
        return build_autopilot(autopilot, scenario, seed, plant_config=plant_config)

    return LinkChoice(
        url=None,
        mock_autopilot=autopilot,
        mock_scenario=scenario,
        mock_seed=seed,
        mock_builder=build,
    )


class RequestLog(logging.Handler):
    """What :mod:`mavdq.link.requests` logged: (kind, attempts, answered) per request."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.requests: list[tuple[str, int, bool]] = []

    def emit(self, record: logging.LogRecord) -> None:
        kind = getattr(record, "request_kind", None)
        if kind is not None:
            self.requests.append((kind, int(record.attempts), bool(record.answered)))


@contextlib.contextmanager
def request_log() -> Iterator[RequestLog]:
    handler = RequestLog()
    logger = logging.getLogger("mavdq.link.requests")
    level = logger.level
    logger.setLevel(logging.DEBUG)
    logger.addHandler(handler)
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
