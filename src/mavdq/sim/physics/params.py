"""Schema of ``configs/mock-*.yaml``: the mock's airframe, inner loops and disturbance scenarios.

Every number a user may tune lives in the YAML; this module only validates it.
``load_mock_config`` turns any problem into one :class:`~mavdq.errors.ConfigError`
line naming the file, the dotted key and what was expected.

Units are SI; angles that a pilot types (rate limits, accelerations) are in
degrees with a ``_deg`` suffix and converted here, never in the hot loop.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from mavdq.config.loader import deep_merge, read_yaml_mapping
from mavdq.config.strict import LAX_TYPES, NonNegativeFloat, PositiveFloat, StrictModel
from mavdq.errors import ConfigError

Fraction = Annotated[float, Field(ge=0.0, le=1.0)]
Vec3 = tuple[float, float, float]
NonNegativeVec3 = tuple[NonNegativeFloat, NonNegativeFloat, NonNegativeFloat]
PositiveVec3 = tuple[PositiveFloat, PositiveFloat, PositiveFloat]


class _Schema(StrictModel):
    model_config = LAX_TYPES  # YAML lists stand for the tuples below


# --- plant ---------------------------------------------------------------------


class Rotor(_Schema):
    """One rotor: position of its hub in body FRD and its spin seen from above."""

    position_m: tuple[float, float] = Field(description="hub x (forward), y (right) in metres")
    direction: Literal["ccw", "cw"] = Field(description="'ccw' or 'cw' seen from above")


class Airframe(_Schema):
    mass_kg: PositiveFloat
    inertia_kg_m2: PositiveVec3 = Field(description="principal inertia Ixx, Iyy, Izz")
    rotors: tuple[Rotor, Rotor, Rotor, Rotor] = Field(
        description="4 rotors in PX4 quad-X motor order"
    )
    max_thrust_per_motor_n: PositiveFloat
    moment_constant_m: PositiveFloat = Field(description="rotor yaw drag torque per newton")
    linear_drag_n_per_m_s: NonNegativeVec3 = Field(description="body FRD drag per m/s airspeed")


class Motors(_Schema):
    time_constant_up_s: PositiveFloat
    time_constant_down_s: PositiveFloat


class InnerLoop(_Schema):
    rate_hz: Annotated[float, Field(ge=250.0)] = Field(description="rate loop, >= 250 Hz")
    setpoint_delay_s: NonNegativeFloat
    torque_input_delay_s: NonNegativeFloat


class RateControl(_Schema):
    """PX4 ``RateControl`` gains, on torque normalised by the allocator (``MC_*RATE_*``)."""

    p: NonNegativeVec3
    i: NonNegativeVec3
    d: NonNegativeVec3
    ff: NonNegativeVec3
    integrator_limit: NonNegativeVec3
    gyro_cutoff_hz: NonNegativeFloat = Field(description="0 = no gyro low-pass")
    dterm_cutoff_hz: PositiveFloat
    rate_limit_deg_s: PositiveVec3
    accel_limit_deg_s2: NonNegativeVec3 = Field(description="setpoint shaping, 0 = off")

    @property
    def rate_limit_rad_s(self) -> Vec3:
        return _radians3(self.rate_limit_deg_s)

    @property
    def accel_limit_rad_s2(self) -> Vec3:
        return _radians3(self.accel_limit_deg_s2)


class AttitudeControl(_Schema):
    """PX4 ``AttitudeControl``: P on the quaternion error (``MC_*_P``, ``MC_YAW_WEIGHT``)."""

    p: NonNegativeVec3
    yaw_weight: Fraction
    rate_limit_deg_s: PositiveVec3

    @property
    def rate_limit_rad_s(self) -> Vec3:
        return _radians3(self.rate_limit_deg_s)


class Allocation(_Schema):
    yaw_margin: NonNegativeFloat = Field(description="PX4 MINIMUM_YAW_MARGIN")


class AngleBoost(_Schema):
    """ArduPilot ``get_throttle_boosted``: thrust / cos(tilt), for the ArduPilot flavour."""

    enabled: bool
    min_cos_tilt: Annotated[float, Field(gt=0.0, le=1.0)]
    inverted_gain: PositiveFloat


class PlantConfig(_Schema):
    physics_rate_hz: PositiveFloat
    airframe: Airframe
    motors: Motors
    reported_hover_thrust: Annotated[float, Field(gt=0.0, lt=1.0)]
    inner_loop: InnerLoop
    rate_control: RateControl
    attitude_control: AttitudeControl
    allocation: Allocation
    angle_boost: AngleBoost

    @model_validator(mode="after")
    def _rate_loop_divides_physics(self) -> PlantConfig:
        ratio = self.physics_rate_hz / self.inner_loop.rate_hz
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"inner_loop.rate_hz ({self.inner_loop.rate_hz:g}) must divide "
                f"physics_rate_hz ({self.physics_rate_hz:g}) into a whole number of steps"
            )
        return self

    @property
    def physics_dt(self) -> float:
        return 1.0 / self.physics_rate_hz

    @property
    def rate_loop_decimation(self) -> int:
        return round(self.physics_rate_hz / self.inner_loop.rate_hz)


# --- scenarios -----------------------------------------------------------------


class Wind(_Schema):
    force_ned_n: Vec3 = (0.0, 0.0, 0.0)


TimeBase = Literal["armed", "boot"]
"""What a scenario event's time counts from: the first arming (so an event lands in the
mission whatever the preflight took) or the mock's boot."""


class Gust(_Schema):
    """1-cosine gust: ``F(t) = F_peak (1 - cos(2π (t - start) / duration)) / 2``.

    ``start_s`` counts from ``time_base``: by default the first arming, since the
    preflight before it takes as long as the link makes it take.
    """

    start_s: NonNegativeFloat
    time_base: TimeBase = "armed"
    duration_s: PositiveFloat
    peak_force_ned_n: Vec3


class Turbulence(_Schema):
    """Dryden-style turbulence (MIL-F-8785C, simplified to first-order per axis)."""

    sigma_m_s: NonNegativeVec3 = Field(description="RMS gust velocity north, east, down")
    length_scale_m: PositiveVec3
    mean_wind_m_s: PositiveFloat = Field(description="speed carrying the frozen field past")


class ModelError(_Schema):
    """True plant = nominal x factor; the inner loops keep the nominal values."""

    mass_factor: PositiveFloat = 1.0
    inertia_factor: PositiveVec3 = (1.0, 1.0, 1.0)


class Sensors(_Schema):
    """White noise (1σ) and constant bias on what the autopilot face publishes."""

    position_noise_m: NonNegativeFloat = 0.0
    position_bias_m: Vec3 = (0.0, 0.0, 0.0)
    velocity_noise_m_s: NonNegativeFloat = 0.0
    velocity_bias_m_s: Vec3 = (0.0, 0.0, 0.0)
    attitude_noise_rad: NonNegativeFloat = 0.0
    attitude_bias_rad: Vec3 = (0.0, 0.0, 0.0)
    """a rotation of the estimate in the body frame: it turns with the vehicle"""
    attitude_tilt_ned_rad: tuple[float, float] = Field(
        default=(0.0, 0.0),
        description="the estimate tilted about north and east, fixed in NED: an "
        "estimator's tilt error keeps its direction while the vehicle yaws",
    )
    rate_noise_rad_s: NonNegativeFloat = 0.0
    rate_bias_rad_s: Vec3 = (0.0, 0.0, 0.0)


class ScheduledReset(_Schema):
    """One estimator position reset at a known time (seconds after the first arming)."""

    at_s: NonNegativeFloat
    step_m: Vec3 = Field(description="the jump of the position estimate, NED metres")


class Estimator(_Schema):
    """A navigation estimate as PX4's SIH/EKF shows an offboard client (DESIGN §7).

    Horizontal position wanders from the truth and the velocity error is independent of
    it, both Gauss-Markov processes (RMS per axis and correlation time; the wander
    smoothed by a further lag), so the position is *not* the integral of the velocity.
    Resets jump the position estimate: at random (mean interval, uniform step length in
    a random horizontal direction) and at ``scheduled`` times. A reset is a step of the
    estimate, not of the vehicle.
    """

    position_wander_m: NonNegativeFloat = 0.0
    position_wander_tau_s: PositiveFloat = 20.0
    position_wander_smoothing_s: NonNegativeFloat = Field(
        default=2.0,
        description="the wander passes a first-order lag this long: an EKF's position is "
        "smooth between its fixes, a bare Gauss-Markov process is not",
    )
    velocity_error_m_s: NonNegativeFloat = 0.0
    velocity_error_tau_s: PositiveFloat = 3.0
    reset_interval_s: NonNegativeFloat = Field(
        default=0.0, description="mean time between random resets (0: none)"
    )
    reset_step_m: tuple[NonNegativeFloat, NonNegativeFloat] = (0.2, 0.5)
    scheduled: tuple[ScheduledReset, ...] = ()

    @model_validator(mode="after")
    def _step_range(self) -> Estimator:
        low, high = self.reset_step_m
        if low > high:
            raise ValueError("reset_step_m: expected [min, max] with min <= max")
        return self


class Telemetry(_Schema):
    """Link effects the MAVLink face applies to what it streams (:mod:`mavdq.sim.autopilot.link`).

    ``gap_probability`` is the chance, per second of flight, that a gap starts;
    a gap silences the attitude/position streams for a length drawn uniformly
    from ``(0, gap_max_s]``.
    """

    latency_s: NonNegativeFloat = 0.0
    gap_probability: Fraction = 0.0
    gap_max_s: NonNegativeFloat = 0.0


class Scenario(_Schema):
    """What the world does to the plant: every field off unless the YAML turns it on."""

    description: str = ""
    wind: Wind = Wind()
    gust: Gust | None = None
    turbulence: Turbulence | None = None
    model_error: ModelError = ModelError()
    cg_offset_m: Vec3 = (0.0, 0.0, 0.0)
    motor_efficiency: tuple[Fraction, Fraction, Fraction, Fraction] = (1.0, 1.0, 1.0, 1.0)
    sensors: Sensors = Sensors()
    estimator: Estimator | None = None
    telemetry: Telemetry = Telemetry()


class MockFile(_Schema):
    plant: PlantConfig
    scenarios: dict[str, dict[str, Any]]


class MockConfig(_Schema):
    """A plant with one resolved scenario: what :class:`~mavdq.sim.physics.Plant` takes."""

    source: str
    scenario_name: str
    plant: PlantConfig
    scenario: Scenario
    scenario_names: tuple[str, ...]

    @property
    def telemetry(self) -> Telemetry:
        return self.scenario.telemetry


# --- loading -------------------------------------------------------------------


def _radians3(v: Vec3) -> Vec3:
    return (math.radians(v[0]), math.radians(v[1]), math.radians(v[2]))


def _first_error(path: str, prefix: str, exc: ValidationError) -> str:
    errors = exc.errors(include_url=False)
    first = errors[0]
    parts = [str(p) for p in first["loc"]]
    more = f" (+{len(errors) - 1} more)" if len(errors) > 1 else ""
    kind = first["type"]
    if kind == "missing" and parts and parts[-1].isdigit():  # a short list
        loc = prefix + ".".join(parts[:-1])
        return f"{path}: {loc}: too few items (item {int(parts[-1]) + 1} missing){more}"
    loc = prefix + ".".join(parts)
    if kind == "missing":
        return f"{path}: {loc}: missing required key{more}"
    if kind == "extra_forbidden":
        return f"{path}: {loc}: unknown key{more}"
    message = str(first["msg"]).removeprefix("Value error, ")
    value = first.get("input")
    if isinstance(value, dict):  # a check across keys: the message names them
        return f"{path}: {loc or '(top level)'}: {message}{more}"
    got = repr(value)
    got = got if len(got) <= 60 else got[:57] + "..."
    return f"{path}: {loc or '(top level)'}: {message}, got {got}{more}"


def _resolve_scenario(
    path: str, raw: dict[str, dict[str, Any]], name: str, seen: tuple[str, ...] = ()
) -> dict[str, Any]:
    """The scenario's mapping with its ``base:`` chain merged underneath."""
    if name in seen:
        chain = " -> ".join((*seen, name))
        raise ConfigError(f"{path}: scenarios.{seen[0]}.base: circular base chain {chain}")
    body = raw[name]
    if not isinstance(body, dict):
        raise ConfigError(f"{path}: scenarios.{name}: expected a mapping, got {body!r}")
    base_name = body.get("base")
    own = {k: v for k, v in body.items() if k != "base"}
    if base_name is None:
        return own
    if base_name not in raw:
        raise ConfigError(
            f"{path}: scenarios.{name}.base: expected one of {', '.join(raw)}, got {base_name!r}"
        )
    return deep_merge(_resolve_scenario(path, raw, base_name, (*seen, name)), own)


def load_mock_config(path: str | Path, scenario: str = "default") -> MockConfig:
    """Read ``path`` and resolve ``scenario`` (its ``base:`` chain merged in)."""
    src = str(path)
    data = read_yaml_mapping(path, expected="a mapping with 'plant' and 'scenarios'")
    try:
        mock = MockFile.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_first_error(src, "", exc)) from None
    if scenario not in mock.scenarios:
        raise ConfigError(
            f"{src}: scenarios: no scenario {scenario!r}; expected one of "
            f"{', '.join(mock.scenarios)}"
        )
    for name in mock.scenarios:  # validate all, so a typo anywhere is caught on any load
        merged = _resolve_scenario(src, mock.scenarios, name)
        try:
            resolved = Scenario.model_validate(merged)
        except ValidationError as exc:
            raise ConfigError(_first_error(src, f"scenarios.{name}.", exc)) from None
        if name == scenario:
            chosen = resolved
    return MockConfig(
        source=src,
        scenario_name=scenario,
        plant=mock.plant,
        scenario=chosen,
        scenario_names=tuple(mock.scenarios),
    )
