"""mavdq's own system and component id on the link (``link.system_id``/``component_id``,
``--source-system``/``--source-component``), in lockstep on the ArduPilot mock: with
SYSID_ENFORCE 1, ArduPilot drops every packet from a system other than SYSID_MYGCS and its
own, without an answer (GCS_Common.cpp GCS_MAVLINK::accept_packet)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from lockstep_harness import (
    X650,
    _Quiet,
    mission_plan,
    on_lockstep_endpoint,
    preflight_lockstep,
    write_mock_config,
    write_short_hover,
)
from mavdq.cli import main
from mavdq.config import load_controller_config
from mavdq.errors import UserError
from mavdq.link import MavlinkEndpoint
from mavdq.link.endpoint import Message
from mavdq.link.profiles import AutopilotProfile
from mavdq.preflight import load_preflight_settings
from mavdq.preflight.identity import (
    GroundStationIds,
    ardupilot_ground_stations,
    request_autopilot_version,
)
from mavdq.service.flight import FlightPlan
from mavdq.service.runner import LinkChoice, fly
from mavdq.sim.autopilot import SigningSetup, build_autopilot

GROUND_STATION = 254
"""the vehicle's SYSID_MYGCS here: not mavdq's default 255"""


def _enforcing_config(tmp_path: Path, **params: float) -> Path:
    """The ArduPilot mock's config with SYSID_ENFORCE 1 and SYSID_MYGCS 254."""
    params.update(SYSID_ENFORCE=1, SYSID_MYGCS=GROUND_STATION)
    return write_mock_config(tmp_path, "ardupilot", params=params)


def _enforcing(tmp_path: Path) -> LinkChoice:
    config = _enforcing_config(tmp_path)
    return LinkChoice(
        url=None,
        mock_autopilot="ardupilot",
        mock_builder=lambda: build_autopilot("ardupilot", autopilot_config=config),
    )


def _plan(tmp_path: Path) -> FlightPlan:
    return replace(
        mission_plan(write_short_hover(tmp_path), tmp_path / "log", X650),
        logs=False,
        set_params=True,
    )


def test_an_enforcing_ardupilot_answers_nothing_and_the_error_names_the_fix(
    tmp_path: Path,
) -> None:
    with pytest.raises(UserError) as refused:  # a LinkError, printed in one line
        fly(_plan(tmp_path), _enforcing(tmp_path), _Quiet())
    message = str(refused.value)
    assert "\n" not in message
    assert "nothing mavdq sent was answered" in message, message
    assert "SYSID_ENFORCE" in message and "mavdq is system 255" in message
    assert "--source-system" in message and "SYSID_MYGCS" in message


@pytest.mark.parametrize(
    ("system", "component"), [(GROUND_STATION, 190), (1, 191)], ids=["its-gcs", "companion"]
)
def test_as_its_ground_station_or_its_own_system_mavdq_flies_it(
    tmp_path: Path, system: int, component: int
) -> None:
    link = replace(_enforcing(tmp_path), source_system=system, source_component=component)
    outcome = fly(_plan(tmp_path), link, _Quiet())
    assert outcome.report["passed"], outcome.report


def test_an_id_outside_1_to_255_is_refused_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    for flag, value in (("--source-system", "0"), ("--source-component", "256")):
        assert main(["fly", "hover", flag, value]) == 2
        err = capsys.readouterr().err.strip()
        assert err.endswith(
            f"{flag} {value}: expected a MAVLink "
            + ("system id 1..255" if flag == "--source-system" else "component id 1..255")
        ), err


def test_preflight_puts_the_dropped_identity_first_and_goes_as_the_ground_station(
    tmp_path: Path,
) -> None:
    mock = _enforcing_config(tmp_path, GUID_OPTIONS=8, GUID_TIMEOUT=1.0)  # no other no-go
    refused = preflight_lockstep(0.0, 0, autopilot_config=mock, flavour="ardupilot")
    first = refused[0]
    assert (first.name, first.ok) == ("MAVLink identity", False), [r.name for r in refused]
    assert "mavdq is system 255 component 190" in first.detail
    assert "SYSID_ENFORCE" in first.fix and "--source-system" in first.fix
    x650 = load_controller_config(X650)
    as_gcs = x650.model_copy(
        update={"link": x650.link.model_copy(update={"system_id": GROUND_STATION})}
    )
    passed = preflight_lockstep(0.0, 0, autopilot_config=mock, flavour="ardupilot", config=as_gcs)
    assert all(r.ok and not r.warning for r in passed), [r for r in passed if not r.ok]
    assert passed[-1].name == "MAVLink identity"
    assert passed[-1].detail == (
        "mavdq is system 254 component 190; nothing else on the link sends as it"
    )


def test_a_parameter_the_autopilot_lacks_is_not_blamed_on_the_id(tmp_path: Path) -> None:
    """A PARAM_VALUE from the target shows it takes mavdq's packets, whatever came before."""
    plan = replace(_plan(tmp_path), param_sets=(("GUID_TIMEOUT", 1.0), ("NO_SUCH_PARAM", 1.0)))
    link = LinkChoice(url=None, mock_autopilot="ardupilot")
    with pytest.raises(UserError) as refused:
        fly(plan, link, _Quiet())
    message = str(refused.value)
    assert "NO_SUCH_PARAM: no PARAM_VALUE" in message and "does this autopilot have it?" in message
    assert "SYSID_ENFORCE" not in message


def test_a_signing_mismatch_is_named_not_the_id(tmp_path: Path) -> None:
    """An autopilot that signs drops mavdq's unsigned packets too: the signing hint says so,
    and the SYSID_ENFORCE one stays out of the way."""
    signing = SigningSetup(b"k" * 32)
    link = LinkChoice(
        url=None,
        mock_autopilot="ardupilot",
        mock_builder=lambda: build_autopilot("ardupilot", signing=signing),
    )
    with pytest.raises(UserError) as refused:
        fly(_plan(tmp_path), link, _Quiet())
    message = str(refused.value)
    assert "--signing-key" in message, message
    assert "SYSID_ENFORCE" not in message


def test_a_px4_that_requires_a_ground_station_is_not_blamed_on_its_estimate(
    tmp_path: Path,
) -> None:
    """NAV_DLL_ACT 1 and nobody beating as a ground station (mavdq as a companion): PX4's
    pre-arm checks fail with the estimate valid, and fly says that, not "no estimate"."""
    mock = write_mock_config(tmp_path, params={"NAV_DLL_ACT": 1})
    plan = _plan(tmp_path)
    plan.config = plan.config.model_copy(
        update={"flight": plan.config.flight.model_copy(update={"estimate_timeout_s": 5.0})}
    )
    link = LinkChoice(
        url=None,
        mock_builder=lambda: build_autopilot("px4", autopilot_config=mock),
        source_system=1,
        source_component=191,
    )
    with pytest.raises(UserError) as refused:
        fly(plan, link, _Quiet())
    message = str(refused.value)
    assert message.startswith("the autopilot's pre-arm checks still fail after 5 s"), message
    assert "estimate is valid" in message and "estimator running" not in message


@pytest.mark.parametrize(
    ("minor", "asked", "found"),
    [
        pytest.param(None, ["SYSID_MYGCS"], (GROUND_STATION, "SYSID_MYGCS"), id="unknown"),
        pytest.param(5, ["SYSID_MYGCS"], (GROUND_STATION, "SYSID_MYGCS"), id="4.5"),
        pytest.param(7, ["MAV_GCS_SYSID"], None, id="4.7-renamed"),
    ],
)
def test_ardupilots_ground_station_id_is_asked_by_the_name_its_firmware_has(
    tmp_path: Path, minor: int | None, asked: list[str], found: tuple[int, str] | None
) -> None:
    """SYSID_MYGCS is MAV_GCS_SYSID from ArduPilot 4.7: AUTOPILOT_VERSION says which one to
    ask (without it the older name goes first). The mock keeps the old name at any version,
    so at "4.7" the read finds nothing and says so."""
    config = write_mock_config(
        tmp_path,
        "ardupilot",
        params={"SYSID_MYGCS": GROUND_STATION},
        version={"major": 4, "minor": minor or 5, "patch": 0},
    )
    names: list[str] = []

    async def read(
        endpoint: MavlinkEndpoint, profile: AutopilotProfile
    ) -> tuple[GroundStationIds | None, str]:
        if minor is not None:
            await request_autopilot_version(endpoint, profile, load_preflight_settings())
        sent = endpoint.send

        def spy(msg: Message) -> None:
            if msg.get_type() == "PARAM_REQUEST_READ" and msg.param_id not in names:
                names.append(msg.param_id)
            sent(msg)

        endpoint.send = spy  # type: ignore[method-assign]
        return await ardupilot_ground_stations(endpoint, profile)

    ids, unread = on_lockstep_endpoint(read, flavour="ardupilot", autopilot_config=config)
    assert names == asked
    if found is None:
        assert ids is None and "MAV_GCS_SYSID: no PARAM_VALUE" in unread, unread
    else:
        assert ids is not None and (ids.low, ids.param) == found and ids.high == ids.low


@pytest.mark.parametrize(
    ("low", "high", "counted"),
    [
        (255, 255, {255}),
        (254, 0, {254}),  # MAV_GCS_SYSID_HI's default 0: the one id
        (250, 255, {250, 251, 252, 253, 254, 255}),
        (250, 249, {250}),  # a range upside down is the low id alone
    ],
)
def test_ardupilot_takes_its_ground_station_ids_as_sysid_is_gcs_does(
    low: int, high: int, counted: set[int]
) -> None:
    """GCS.cpp sysid_is_gcs: MAV_GCS_SYSID alone unless MAV_GCS_SYSID_HI is above it."""
    ids = GroundStationIds(low, high, "MAV_GCS_SYSID")
    assert {system for system in range(256) if ids.counts(system)} == counted
