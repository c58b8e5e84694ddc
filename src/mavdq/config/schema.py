"""Schema of ``configs/*.yaml``: every tunable number of the controller, validated.

The input level (DESIGN §2) decides how a channel's nominal model is written:

* ``input: rate`` — the autopilot's rate loop is the actuator. x/y give
  ``{a0, a1, b1, tau}`` (so ``a2 = 0, a3 = -1/tau, b2 = 1/tau``), yaw gives
  ``{a0, tau}`` (``a1 = -1/tau, b = 1/tau``), height gives
  ``{a0, a1, hover_thrust}`` (``b_z = g / hover_thrust``).
* ``input: torque`` — the paper's own interface (Table 1): x/y give
  ``{a0, a1, b1, a2, a3, b2}``, yaw and height give ``{a0, a1, b}``.

Pydantic checks shape and type; :mod:`mavdq.config.loader` adds the checks that
need the model (``A_iH`` Hurwitz) and turns errors into one line each.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from mavdq.config.link_schema import LinkSettings
from mavdq.config.strict import NonNegativeFloat, PositiveFloat, StrictModel

# --- nominal models (Eqs. 1-2) -------------------------------------------------


class _RateLevelModel(StrictModel):
    """What every rate-level model may carry besides its dynamics."""

    delay_s: NonNegativeFloat | None = Field(
        default=None,
        description="input delay, s, as `mavdq identify` measured it: the delay `mavdq tune`'s "
        "delay-margin rule multiplies (absent: DESIGN §7's figure)",
    )


class AngleChannelRateModel(_RateLevelModel):
    """x/y at rate level: ``ξ'' = a0 ξ + a1 ξ' + b1 angle``, ``angle' ≈ rate_cmd`` lagged by tau."""

    a0: float
    a1: float
    b1: PositiveFloat
    tau: PositiveFloat


class AngleChannelTorqueModel(StrictModel):
    """x/y at torque level, Eq. 1: ``angle'' = a2 angle + a3 angle' + b2 u``."""

    a0: float
    a1: float
    b1: PositiveFloat
    a2: float
    a3: float
    b2: PositiveFloat


class YawRateModel(_RateLevelModel):
    """Yaw at rate level: ``ψ'' = a0 ψ - ψ'/tau + ψ'_cmd/tau``."""

    a0: float
    tau: PositiveFloat


class SecondOrderTorqueModel(StrictModel):
    """Yaw or height at torque level, Eq. 2: ``y'' = a0 y + a1 y' + b u``."""

    a0: float
    a1: float
    b: PositiveFloat


class HeightRateModel(_RateLevelModel):
    """Height with normalised thrust: ``ξ_z'' = a0 ξ_z + a1 ξ_z' + (g/T_hover)(T - T_hover)``."""

    a0: float
    a1: float
    hover_thrust: Annotated[float, Field(gt=0.0, lt=1.0)]


# --- channels: model + nominal gains (Eq. 6) + robust filter (Eq. 8) -----------


def _gain_vector(value: list[float], length: int, symbols: str) -> list[float]:
    if len(value) != length:
        raise ValueError(f"expected {length} numbers [{symbols}], got {len(value)} numbers")
    return value


class _AngleChannel(StrictModel):
    K: list[float] = Field(description="K_i = [k1 k2 k3 k4] on e_i1..e_i4")
    f: PositiveFloat = Field(description="robust filter bandwidth f_i, rad/s (Eq. 8)")

    @field_validator("K")
    @classmethod
    def _four_gains(cls, value: list[float]) -> list[float]:
        return _gain_vector(value, 4, "k1 k2 k3 k4 for e_1..e_4")


class _SecondOrderChannel(StrictModel):
    K: list[float] = Field(description="K_j = [k1 k2] on e_j1, e_j2")
    f: PositiveFloat = Field(description="robust filter bandwidth f_j, rad/s (Eq. 8)")

    @field_validator("K")
    @classmethod
    def _two_gains(cls, value: list[float]) -> list[float]:
        return _gain_vector(value, 2, "k1 k2 for e_1, e_2")


class AngleChannelRate(_AngleChannel):
    model: AngleChannelRateModel


class AngleChannelTorque(_AngleChannel):
    model: AngleChannelTorqueModel


class YawChannelRate(_SecondOrderChannel):
    model: YawRateModel


class SecondOrderChannelTorque(_SecondOrderChannel):
    model: SecondOrderTorqueModel


class HeightChannelRate(_SecondOrderChannel):
    model: HeightRateModel


class RateChannels(StrictModel):
    x: AngleChannelRate
    y: AngleChannelRate
    yaw: YawChannelRate
    z: HeightChannelRate


class TorqueChannels(StrictModel):
    x: AngleChannelTorque
    y: AngleChannelTorque
    yaw: SecondOrderChannelTorque
    z: SecondOrderChannelTorque


# --- limits, output mapping, failsafes -------------------------------------------


class _VerticalSpeedLimits(StrictModel):
    """Climb and descent speed, enforced on the height channel's input (both levels)."""

    climb_speed_max_m_s: PositiveFloat = Field(description="fastest climb, m/s")
    descent_speed_max_m_s: PositiveFloat = Field(description="fastest descent, m/s")
    vertical_speed_gain: PositiveFloat = Field(
        description="1/s; near the vertical-speed limits the height channel's acceleration "
        "command is held to vertical_speed_gain * (limit - vertical speed)"
    )


class RateLimits(_VerticalSpeedLimits):
    """Saturation of the rate-level outputs; the compensators see the applied values."""

    tilt_deg: Annotated[float, Field(gt=0.0, lt=80.0)] = Field(
        description="the vehicle's tilt (cos tilt = cos roll cos pitch) above this is pulled "
        "back, as PX4's MPC_TILTMAX_AIR and ArduPilot's ANGLE_MAX bound it"
    )
    tilt_rate_gain: PositiveFloat = Field(
        description="1/s; near the tilt limit the angle channel's rate command, and the "
        "tilt's own rate, are held to tilt_rate_gain * (tilt limit - angle or tilt)"
    )
    roll_pitch_rate_dps: PositiveFloat
    yaw_rate_dps: PositiveFloat
    thrust_min: Annotated[float, Field(ge=0.0, lt=1.0)]
    thrust_max: Annotated[float, Field(gt=0.0, le=1.0)]

    @model_validator(mode="after")
    def _thrust_range(self) -> RateLimits:
        if not self.thrust_min < self.thrust_max:
            raise ValueError(
                f"thrust_min {self.thrust_min:g} must be below thrust_max {self.thrust_max:g}"
            )
        return self


class TorqueLimits(_VerticalSpeedLimits):
    """Saturation of the torque-level outputs (paper interface)."""

    tilt_deg: Annotated[float, Field(gt=0.0, lt=80.0)] = Field(
        description="the vehicle's tilt (cos tilt = cos roll cos pitch) above this is pulled "
        "back, as at rate level"
    )
    tilt_rate_gain: PositiveFloat = Field(
        description="1/s; near the tilt limit each angle, and the tilt itself, is to turn "
        "at no more than tilt_rate_gain * (tilt limit - angle or tilt)"
    )
    tilt_accel_gain: PositiveFloat = Field(
        description="1/s; the angular acceleration, and the tilt's own, held to "
        "tilt_accel_gain * (that rate - the angle's or the tilt's rate)"
    )
    angular_accel_max: PositiveFloat = Field(description="rad/s², per axis")
    thrust_min_n: NonNegativeFloat
    thrust_max_n: PositiveFloat

    @model_validator(mode="after")
    def _thrust_range(self) -> TorqueLimits:
        if not self.thrust_min_n < self.thrust_max_n:
            raise ValueError(
                f"thrust_min_n {self.thrust_min_n:g} must be below "
                f"thrust_max_n {self.thrust_max_n:g}"
            )
        return self


class TorqueOutput(StrictModel):
    """Nominal rigid body used to turn the paper's u_1..u_4 into torques and lift."""

    mass_kg: PositiveFloat
    inertia_kg_m2: list[PositiveFloat]

    @field_validator("inertia_kg_m2")
    @classmethod
    def _three(cls, value: list[float]) -> list[float]:
        return _gain_vector(value, 3, "Ixx Iyy Izz")


class Failsafe(StrictModel):
    telemetry_timeout_s: PositiveFloat = Field(
        description="older ATTITUDE/LOCAL_POSITION_NED is stale"
    )
    stale_land_after_s: PositiveFloat = Field(description="stale this long -> land")
    link_loss_s: PositiveFloat = Field(description="no autopilot HEARTBEAT this long -> link lost")
    link_resume_wait_s: PositiveFloat = Field(
        description="with --resume, wait this long for a lost link to return before ending "
        "the flight"
    )


class SampleLimits(StrictModel):
    """Telemetry beyond these is absurd: rejected, counted, never fed to the controller."""

    max_position_m: PositiveFloat = Field(description="|x|, |y|, |z| of LOCAL_POSITION_NED")
    max_speed_m_s: PositiveFloat = Field(description="|vx|, |vy|, |vz| of LOCAL_POSITION_NED")
    max_body_rate_dps: PositiveFloat = Field(description="|p|, |q|, |r| of ATTITUDE")
    max_angle_deg: PositiveFloat = Field(description="|roll|, |pitch|, |yaw| of ATTITUDE")
    reboot_time_drop_s: PositiveFloat = Field(
        description="time_boot_ms falling by more than this is an autopilot reboot, not a "
        "reordered packet"
    )


# what both fence shapes take
FenceMargin = Annotated[
    NonNegativeFloat,
    Field(
        description="the reference is kept this far inside the fence, so tracking error "
        "does not carry the vehicle out"
    ),
]
FenceLandAfter = Annotated[
    NonNegativeFloat, Field(description="the mission pushing out of the fence this long -> land")
]


class CylinderFence(StrictModel):
    """A vertical cylinder around the take-off point."""

    shape: Literal["cylinder"]
    radius_m: PositiveFloat = Field(description="horizontal distance from the take-off point")
    height_max_m: PositiveFloat = Field(description="ceiling above the take-off point")
    margin_m: FenceMargin
    land_after_s: FenceLandAfter

    @model_validator(mode="after")
    def _room_inside(self) -> CylinderFence:
        _check_margin(self.margin_m, radius_m=self.radius_m, height_max_m=self.height_max_m)
        return self


class BoxFence(StrictModel):
    """A box in NED around the take-off point (which must lie inside it)."""

    shape: Literal["box"]
    north_min_m: Annotated[float, Field(lt=0.0)] = Field(description="m from take-off, < 0")
    north_max_m: PositiveFloat = Field(description="m from take-off, > 0")
    east_min_m: Annotated[float, Field(lt=0.0)] = Field(description="m from take-off, < 0")
    east_max_m: PositiveFloat = Field(description="m from take-off, > 0")
    height_max_m: PositiveFloat = Field(description="ceiling above the take-off point")
    margin_m: FenceMargin
    land_after_s: FenceLandAfter

    @model_validator(mode="after")
    def _room_inside(self) -> BoxFence:
        _check_margin(
            self.margin_m,
            north_min_m=-self.north_min_m,
            north_max_m=self.north_max_m,
            east_min_m=-self.east_min_m,
            east_max_m=self.east_max_m,
            height_max_m=self.height_max_m,
        )
        return self


def _check_margin(margin: float, **extents: float) -> None:
    for name, extent in extents.items():
        if margin >= extent:
            raise ValueError(
                f"margin_m {margin:g} leaves no room inside the fence ({name} is {extent:g})"
            )


Geofence = Annotated[CylinderFence | BoxFence, Field(discriminator="shape")]
"""Where the vehicle may fly, relative to its take-off point (a mission may override it)."""


class FenceBrake(StrictModel):
    """What the geofence's brake needs beyond the channels' models, gains and limits
    (:func:`mavdq.service.geofence.fence_brake` derives the rest)."""

    response_delay_s: NonNegativeFloat = Field(
        description="s from a setpoint leaving mavdq to the autopilot acting on it (link and "
        "autopilot transport, in no channel model): the vehicle runs on at full speed "
        "that long"
    )


class EstimateSettings(StrictModel):
    """How the service keeps the controller calm on a navigation estimate that resets or
    whose position and velocity disagree (:mod:`mavdq.service.estimate`)."""

    reset_min_step_m: PositiveFloat = Field(
        description="a position step beyond what the velocity explains, at least this "
        "long, is an estimator reset: the reference frame is shifted by it"
    )
    reset_gate_sigmas: PositiveFloat = Field(
        description="... and at least this many standard deviations of the usual "
        "sample-to-sample innovation (noise is never taken for a reset)"
    )
    innovation_tau_s: PositiveFloat = Field(
        description="s over which that standard deviation is averaged"
    )
    velocity_consistency_rad_s: NonNegativeFloat = Field(
        description="bandwidth of the correction that makes the velocity agree with the "
        "position's own rate of change below it (0: velocity used as reported)"
    )
    max_gap_s: PositiveFloat = Field(
        description="samples further apart than this restart the guard (no reset is "
        "inferred across a telemetry gap); a reset counter change this soon after a reset "
        "inferred from its step is that reset, not another"
    )


class ExtendedSettings(StrictModel):
    """What ``--controller extended`` adds to the paper's channels
    (:mod:`mavdq.control.extended`, docs/extended.md)."""

    f_o: PositiveFloat = Field(
        description="rad/s: bandwidth of the robust filter F_o(p) = f_o²/(p + f_o)² of the "
        "translational compensator on ξ'' = a0 ξ + a1 ξ' + b1 (θ + Δθ)"
    )


class ChannelExcitation(StrictModel):
    """One channel's excitation, in the channel's input units: rad/s of ``θ_ch'`` (x, y)
    or ``ψ'`` (yaw), normalised thrust (z)."""

    doublet_amplitude: PositiveFloat = Field(description="height of each doublet pulse")
    doublet_width_s: PositiveFloat = Field(description="length of each of its two pulses, s")
    multisine_amplitude: PositiveFloat = Field(description="peak of the multisine")


class ExcitationChannels(StrictModel):
    x: ChannelExcitation
    y: ChannelExcitation
    yaw: ChannelExcitation
    z: ChannelExcitation


class ExcitationLimits(StrictModel):
    """A breach ends the excitation for the rest of the flight: the controller alone
    holds the hover."""

    tilt_deg: Annotated[float, Field(gt=0.0, lt=45.0)] = Field(
        description="|roll| or |pitch| above this"
    )
    offset_m: PositiveFloat = Field(description="distance from the hover point above this")
    yaw_offset_deg: Annotated[float, Field(gt=0.0, lt=180.0)] = Field(
        description="heading error above this"
    )


class ExcitationSettings(StrictModel):
    """The flight of ``mavdq identify`` (:mod:`mavdq.identify.excitation`):
    take off, hover, then per channel doublets, a rest, a multisine, a rest."""

    hover_height_m: PositiveFloat = Field(description="hover height above the take-off point")
    takeoff_s: PositiveFloat = Field(description="shaped climb time")
    settle_s: NonNegativeFloat = Field(description="hover before the first channel's doublets")
    rest_s: PositiveFloat = Field(description="hover after each doublet train and multisine")
    doublets: Annotated[int, Field(ge=1, le=100)] = Field(description="doublets per channel")
    doublet_gap_s: NonNegativeFloat = Field(description="rest after each doublet")
    multisine_s: PositiveFloat = Field(description="length of each channel's multisine")
    multisine_band_hz: list[PositiveFloat] = Field(
        min_length=2, max_length=2, description="[lowest, highest] tone"
    )
    multisine_tones: Annotated[int, Field(ge=1, le=200)]
    multisine_fade_s: NonNegativeFloat = Field(description="cosine fade in and out")
    channels: ExcitationChannels
    limits: ExcitationLimits

    @model_validator(mode="after")
    def _band_in_order(self) -> ExcitationSettings:
        low, high = self.multisine_band_hz
        if not low < high:
            raise ValueError(f"multisine_band_hz {list(self.multisine_band_hz)}: low < high")
        if 2.0 * self.multisine_fade_s >= self.multisine_s:
            raise ValueError("multisine_fade_s: fading in and out takes the whole multisine_s")
        return self


class FlightSettings(StrictModel):
    """How ``mavdq fly`` walks a flight through its stages."""

    estimate_timeout_s: PositiveFloat = Field(
        description="wait this long for a valid position estimate (ArduPilot SITL needs ~40 s)"
    )
    liftoff_height_m: PositiveFloat = Field(
        description="compensators hold their states until the vehicle is this high: on the "
        "ground every input looks like a disturbance"
    )
    hold_before_land_s: NonNegativeFloat = Field(
        description="after Ctrl-C/SIGTERM or a geofence, hold position this long, then land"
    )
    land_timeout_s: PositiveFloat = Field(description="wait this long for touchdown and disarm")
    log_flush_period_s: PositiveFloat = Field(description="the flight CSV is written this often")


class _ControllerConfigBase(StrictModel):
    name: str
    description: str = ""
    loop_rate_hz: Annotated[float, Field(gt=0.0, le=2000.0)]
    reference_feedforward: bool = Field(
        description="add the reference feed-forward that makes Eq. 3 exact for a moving "
        "reference (DESIGN §3); the paper's Table 1 controller has none"
    )
    failsafe: Failsafe
    samples: SampleLimits
    estimate: EstimateSettings
    geofence: Geofence
    fence_brake: FenceBrake
    flight: FlightSettings
    link: LinkSettings
    extended: ExtendedSettings | None = Field(
        default=None,
        description="--controller extended: the paper's channels plus a compensator on the "
        "translational sub-chain (absent: that controller refuses the config)",
    )
    excitation: ExcitationSettings | None = Field(
        default=None,
        description="the identification flight of `mavdq identify` (absent: identify "
        "refuses to fly, naming configs/x650.yaml's section to copy)",
    )


class CascadeGains(StrictModel):
    """Gains of ``--controller cascade`` (:mod:`mavdq.control.cascade`), named after the PX4
    parameters they stand for (``xy_vel_p_acc`` is ``MPC_XY_VEL_P_ACC``). Its tilt, thrust,
    rate and vertical-speed limits and its hover thrust are the config's ``limits`` and
    ``channels.z.model.hover_thrust``, shared with the paper's controller."""

    xy_p: PositiveFloat = Field(description="MPC_XY_P: m/s of velocity per m of position error")
    z_p: PositiveFloat = Field(description="MPC_Z_P: m/s of velocity per m of height error")
    xy_vel_p_acc: PositiveFloat = Field(description="MPC_XY_VEL_P_ACC: m/s² per m/s")
    xy_vel_i_acc: NonNegativeFloat = Field(description="MPC_XY_VEL_I_ACC: m/s² per m")
    xy_vel_d_acc: NonNegativeFloat = Field(description="MPC_XY_VEL_D_ACC: m/s² per m/s²")
    z_vel_p_acc: PositiveFloat = Field(description="MPC_Z_VEL_P_ACC: m/s² per m/s")
    z_vel_i_acc: NonNegativeFloat = Field(description="MPC_Z_VEL_I_ACC: m/s² per m")
    z_vel_d_acc: NonNegativeFloat = Field(description="MPC_Z_VEL_D_ACC: m/s² per m/s²")
    veld_lp_hz: NonNegativeFloat = Field(
        description="MPC_VELD_LP: low-pass cutoff of the velocity derivative, Hz (0: none)"
    )
    xy_vel_max_m_s: PositiveFloat = Field(description="MPC_XY_VEL_MAX: horizontal speed, m/s")
    thr_xy_marg: Annotated[float, Field(ge=0.0, lt=1.0)] = Field(
        description="MPC_THR_XY_MARG: thrust kept for horizontal control when vertical saturates"
    )
    roll_p: PositiveFloat = Field(description="MC_ROLL_P: rad/s per rad")
    pitch_p: PositiveFloat = Field(description="MC_PITCH_P: rad/s per rad")
    yaw_p: PositiveFloat = Field(description="MC_YAW_P: rad/s per rad")
    yaw_weight: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        description="MC_YAW_WEIGHT: share of yaw in the attitude error, tilt first"
    )


class RateControllerConfig(_ControllerConfigBase):
    input: Literal["rate"]
    channels: RateChannels
    limits: RateLimits
    cascade: CascadeGains | None = Field(
        default=None, description="gains of --controller cascade (PX4-style baseline)"
    )


class TorqueControllerConfig(_ControllerConfigBase):
    input: Literal["torque"]
    channels: TorqueChannels
    limits: TorqueLimits
    torque_output: TorqueOutput


ControllerConfig = RateControllerConfig | TorqueControllerConfig
