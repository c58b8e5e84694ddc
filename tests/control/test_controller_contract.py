"""One contract test over every registered controller (STYLE: RotorPy's template test):
a new controller cannot silently break the interface the service flies."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flight_harness import PointQuad, fly, hold
from mavdq.control.base import ControllerStatus, status_is_complete
from mavdq.control.registry import CONTROLLERS, make_controller
from mavdq.control.types import RateSetpoint, Reference, TorqueSetpoint, VehicleState
from mavdq.errors import UserError
from mavdq.model.channel_model import CHANNELS
from mavdq.service.loop import TickRecord
from mavdq.service.recorder import COLUMNS, FlightRecorder

STATE = VehicleState((0.1, -0.2, -1.0), (0.0, 0.1, 0.0), (0.02, -0.01, 0.3), (0.0, 0.0, 0.0))
REF = Reference(position=(0.0, 0.0, -1.2), yaw=0.2)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
@pytest.mark.parametrize("config_name", ["x650", "paper"])
def test_controller_contract(name: str, config_name: str, request) -> None:
    config = request.getfixturevalue(config_name)
    try:
        controller = make_controller(name, config)
    except UserError as refusal:
        # A controller may refuse a config it cannot fly (another input level, a section of
        # its own missing), in one line naming the config; every controller flies the
        # rate-level x650 (DESIGN §2's MAVLink interface).
        assert config.input != "rate", refusal
        assert config.name in str(refusal) and "\n" not in str(refusal)
        return
    assert controller.name == name
    assert controller.dt == pytest.approx(1.0 / config.loop_rate_hz)
    assert controller.input_level == config.input
    controller.reset(STATE, REF)
    setpoint = controller.update(STATE, REF)
    kind = RateSetpoint if config.input == "rate" else TorqueSetpoint
    assert isinstance(setpoint, kind)
    values = (
        (*setpoint.body_rates, setpoint.thrust)
        if isinstance(setpoint, RateSetpoint)
        else (*setpoint.torque_frd, setpoint.thrust_n)
    )
    assert all(math.isfinite(v) for v in values)
    controller.set_frozen(True)
    controller.update(STATE, REF)
    controller.set_frozen(False)
    controller.resume(STATE, REF)  # in the air again: starts without a transient too
    resumed = controller.update(STATE, REF)
    assert isinstance(resumed, kind)
    status = controller.status()
    assert isinstance(status, ControllerStatus)
    assert status_is_complete(status, controller.log_columns) == []
    for ch in CHANNELS:
        assert all(math.isfinite(v) for v in status.errors[ch]), ch
        terms = status.channels[ch]
        assert all(math.isfinite(v) for v in (terms.u, terms.u_N, terms.u_R)), ch
    assert all(isinstance(name, str) and name for name in controller.log_columns)
    assert len(set(controller.log_columns) | set(COLUMNS)) == len(COLUMNS) + len(
        controller.log_columns
    ), "a controller's log column must not shadow the recorder's own"
    # the setpoints the loop sends without running the controller are the controller's own
    for neutral in (controller.idle_setpoint(), controller.level_setpoint(0.1, -0.2)):
        assert isinstance(neutral, kind)
    idle = controller.idle_setpoint()
    assert (idle.thrust if isinstance(idle, RateSetpoint) else idle.thrust_n) == 0.0
    level = controller.level_setpoint(0.1, -0.2)
    if isinstance(level, RateSetpoint):  # rolled right and pitched down: pull back to level
        assert level.body_rates[0] < 0.0 < level.body_rates[1] and level.thrust > 0.0
    else:
        assert level.thrust_n > 0.0
    for unknown in (math.nan, math.inf):  # no usable attitude: level, never a NaN or a full rate
        blind = controller.level_setpoint(unknown, 0.0)
        if isinstance(blind, RateSetpoint):
            assert blind.body_rates == (0.0, 0.0, 0.0) and blind.thrust > 0.0, blind


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
async def test_the_flight_log_records_every_controllers_status(name: str, x650, tmp_path) -> None:
    """The recorder reads only the contract: one CSV row per tick, as wide as its header."""
    controller = make_controller(name, x650)
    controller.reset(STATE, REF)
    setpoint = controller.update(STATE, REF)
    recorder = FlightRecorder(tmp_path / "flight.csv", controller, 60.0)
    await recorder.start()
    recorder.observe_state(STATE)
    recorder(TickRecord(0.01, 0.0, "hold", False, False, REF, setpoint))
    recorder(TickRecord(0.02, 0.0, "idle", False, False, None, controller.idle_setpoint()))
    await recorder.close()
    header, *rows = (tmp_path / "flight.csv").read_text().splitlines()
    assert header.split(",") == list(recorder.columns)
    assert len(rows) == 2 and all(len(row.split(",")) == len(recorder.columns) for row in rows)
    flown = dict(zip(recorder.columns, rows[0].split(","), strict=True))
    assert flown["e_x1"] != "nan" and flown["uN_z"] != "nan"


def test_an_incomplete_status_is_named_not_recorded_as_nonsense(x650) -> None:
    controller = make_controller("paper", x650)
    controller.reset(STATE, REF)
    controller.update(STATE, REF)
    status = controller.status()
    short = dataclasses.replace(
        status,
        errors={**status.errors, "yaw": (0.0,)},
        channels={k: v for k, v in status.channels.items() if k != "z"},
    )
    assert status_is_complete(short, ()) == [
        "errors[yaw]: 1 values, expected 2",
        "channels[z] missing",
    ]
    assert status_is_complete(status, ("one",)) == ["extra: 0 values for 1 log columns"]


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_every_controller_holds_a_point(name: str, x650) -> None:
    controller = make_controller(name, x650)
    plant = PointQuad(hover_thrust=x650.channels.z.model.hover_thrust)
    plant.position[:] = (0.0, 0.0, -1.0)
    fly(controller, plant, hold((0.5, -0.5, -1.2), 0.3), seconds=8.0)
    np.testing.assert_allclose(plant.position, (0.5, -0.5, -1.2), atol=0.05)


def test_nominal_leaves_the_hover_thrust_error_the_paper_removes(x650) -> None:
    """The plant hovers at 0.574 while the model says 0.55: a constant input disturbance.
    The compensator removes it; the nominal loop keeps the final-value offset."""
    final = {}
    for name in ("paper", "nominal"):
        controller = make_controller(name, x650)
        plant = PointQuad(hover_thrust=0.574)
        plant.position[:] = (0.0, 0.0, -1.0)
        fly(controller, plant, hold((0.0, 0.0, -1.0)), seconds=15.0)
        final[name] = plant.position[2] + 1.0
    assert abs(final["paper"]) < 0.005
    assert abs(final["nominal"]) > 0.02


def test_unknown_controller_is_a_user_error(x650) -> None:
    with pytest.raises(UserError, match="expected one of"):
        make_controller("pid", x650)
