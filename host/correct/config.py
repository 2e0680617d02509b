"""Settings of the correction methods (one ``[correction]`` TOML table; SI units, radians)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

from uavarm.config import ArmParams

MASS_SOURCES = ("config", "estimate", "config+estimate")
PAYLOAD_THRUST = ("auto", "on", "off")
AUTOPILOTS = ("generic", "px4", "ardupilot")
MODEL_CHOICES = ("thesis", "selected")
YAW_METHODS = ("loop", "model")
SAWTOOTH_ONSETS = ("motion", "prediction")


@dataclass(frozen=True)
class CorrectionConfig:
    """Every knob of the corrections; defaults are the documented choices."""

    # Limits (thesis-independent safety).
    max_tilt_rad: float = math.radians(5.0)  # roll/pitch addition, on the tilt magnitude
    max_yaw_rad: float = math.radians(10.0)
    max_offset_m: float = 0.5
    tilt_rate_rad_s: float = math.radians(90.0)
    yaw_rate_rad_s: float = math.radians(90.0)
    offset_rate_mps: float = 1.0
    # Staleness: full output up to fade_start_s of telemetry age, zero from stale_after_s.
    fade_start_s: float = 0.03
    stale_after_s: float = 0.05
    # Timing of the attitude loop: the corrections lead by attitude_tau_s + latency_s.
    attitude_tau_s: float = 0.09  # the simulator's attitude loop (1 / kp_angle)
    latency_s: float = 0.02
    # The flight controller's attitude loop as configured on it (PX4/MRS parameters, not
    # measured): yaw time constant, rate-loop bandwidth, integral gain and clamp, and the
    # nominal inertia its torques are scaled with (NaN: unknown, no torque feed-forward).
    yaw_tau_s: float = 0.25
    rate_bandwidth_rad_s: float = 25.0
    rate_integral_gain: float = 2.0  # 1/s, relative to the proportional term
    rate_integral_limit_nm: float = 1.0
    uav_jxx_kgm2: float = math.nan
    uav_jyy_kgm2: float = math.nan
    uav_jzz_kgm2: float = math.nan
    # Or the autopilot's own structure and published parameters: autopilot "px4" or
    # "ardupilot" (the loop keys above are then not used), its parameters that differ from the
    # published defaults as a table ([correction.autopilot_params], lowercase names such as
    # mc_roll_p or atc_rat_yaw_p), and the airframe's N m per normalized torque unit of the
    # autopilot's allocation (PX4: from the rotor geometry, e.g. 6.74 N m roll / pitch and
    # 0.96 N m yaw for 6 x 10 N rotors at 0.275 m with a 0.016 m yaw drag arm).
    autopilot: str = "generic"
    autopilot_params: tuple[tuple[str, float], ...] = ()
    torque_unit_roll_nm: float = math.nan
    torque_unit_pitch_nm: float = math.nan
    torque_unit_yaw_nm: float = math.nan
    # Torque feed-forward (feedforward, oracle): angle offsets that meet the arm's torque until
    # the loop's integrator holds it, read from the preview torque_lead_s ahead (the rotors'
    # torque lag plus the cycle latency).
    torque_feedforward: bool = True
    torque_lead_s: float = 0.03
    # Part of the torque feed-forward: the arm's yaw reaction to the UAV's roll and pitch
    # accelerations (products of inertia; see host/correct/coupling.py), predicted from the
    # attitude command through the loop above and the rotors' first-order lag.
    inertial_coupling: bool = True
    motor_time_constant_s: float = 0.0  # the rotors' thrust lag (0: none modelled)
    # The arm follows its plan this much later (servo tracking): previews are read this much
    # earlier than the leads alone ask.
    arm_lag_s: float = 0.0
    # The plan ahead is shifted by the measured-minus-planned wrench smoothed over this time
    # constant (None: the plan as it is); the yaw torque over its own. Yaw is not anchored by
    # default: no standing yaw torque exists to learn (gravity has no moment about the joint-1
    # axis; the servos' sag is in the preview), and the measured yaw torque, from twice
    # differentiated joint ticks, lags the plan, so its smoothed difference only biased the
    # plan (0.003 N m, 10 % of a sweep's peak, left after the first joint-1 sweep).
    anchor_tau_s: float | None = 0.1
    yaw_anchor_tau_s: float | None = None
    mirrored_lead_s: float | None = None  # None: the same lead
    preview_max_age_s: float = 0.3
    # Residual switch-off.
    residual_switch: bool = True
    residual_ratio_bound: float = 4.0  # RMS of residual / model's test residual RMS
    # ... times the residual's own RMS ratio while the arm is quiet (noisier state estimates
    # than the identification flights had), at least 1 and at most this (1: no such scaling).
    residual_baseline_max: float = 10.0
    residual_floor_mps2: float = 0.3  # and at least this much (x, y, z)
    residual_floor_radps: float = 0.1  # (yaw)
    preview_force_bound_n: float = 0.8  # RMS of measured - previewed wrench
    # 0.2 N m: the heavy arm's passive swing while the UAV itself manoeuvres stays below it
    # (0.15 N m with 0.5 kg at 0.3 m); a link stopped 20 degrees short of its plan does not.
    preview_torque_bound_nm: float = 0.2
    preview_offset_tau_s: float | None = 1.0  # standing plan offsets learnt (None: none)
    residual_tau_s: float = 0.5
    residual_recover_s: float = 1.0
    # Mass parameter (thesis 8.4).
    uav_mass_kg: float = math.nan  # the UAV without the arm; NaN: unknown
    arm_mass_kg: float = math.nan  # base + link without payload; NaN: from [arm] m1 + m2
    payload_kg: float = math.nan  # configured payload; NaN: from [arm] m3
    mass_source: str = "config+estimate"
    mass_static_s: float = 0.5  # the wrench must be still this long for an estimate
    mass_static_force_n: float = 0.05  # still: force within this of its running mean
    mass_min_change_kg: float = 0.02
    mass_rate_kg_s: float = 0.5
    # A pick-up announced ahead (PAYLOAD_EVENT): its weight as a collective-thrust addition
    # through the adder, for an autopilot whose hover-thrust change keeps the thrust (PX4):
    # "auto" (px4 only), "on", "off" (host/correct/mass.py).
    payload_thrust: str = "auto"
    # A payload correction (the firmware's estimate adopted) this soon after an announced
    # pick-up corrects the weight that event added (thrust addition and all).
    payload_correction_s: float = 0.0
    # The payload from the hover thrust (host/correct/payload.py): averaged over this long of
    # still hover; a firmware payload further off than min_kg (and no confident estimate of
    # its own) is corrected with a PAYLOAD_EVENT CORRECT, when its payload_source estimates.
    payload_from_thrust: bool = True
    payload_from_thrust_s: float = 0.5
    payload_from_thrust_min_kg: float = 0.05
    # Thesis method (eq. 55, fig. 19).
    q_rad_per_mps2: float | None = None  # None: identified (model file), else 1/g
    # The model: the identification's selected structures, or the thesis's own forms (eq. 42
    # shared by x and y, eq. 46), which cannot follow an arm torque's transient here
    # (docs/identification.md).
    thesis_model: str = "selected"
    sawtooth: bool = True
    sawtooth_s: float = 1.5  # one tooth's length, tuned on the variant scenarios
    # What starts a tooth: "motion" (every arm motion the firmware's JOINT_STATE shows; the
    # prediction's trigger without one), "prediction" (the predicted acceleration above
    # sawtooth_trigger_mps2 after sawtooth_rearm_s below it).
    sawtooth_onset: str = "motion"
    sawtooth_trigger_mps2: float = 0.05
    sawtooth_rearm_s: float = 0.5
    # Mirrored method (8.2).
    mirrored_model: str = "selected"
    # Feed-forward yaw: a static gain (rad of yaw reference per N m of arm yaw torque), else
    # yaw_method "loop" (the attitude loop's yaw path, as roll and pitch; needs the inertia) or
    # "model": invert the yaw model ("selected" or "thesis" form), led by yaw_lead_s (None:
    # latency_s). "loop" without a configured loop falls back to the model.
    yaw_gain_rad_per_nm: float | None = None
    yaw_method: str = "loop"
    yaw_model: str = "selected"
    yaw_lead_s: float | None = None
    # Episodes: the deviation predictor restarts after the arm is still this long.
    reset_quiet_s: float = 3.0
    quiet_force_n: float = 0.05
    quiet_torque_nm: float = 0.005

    @property
    def lead_s(self) -> float:
        """How far ahead the attitude corrections look."""
        return self.attitude_tau_s + self.latency_s

    def __post_init__(self) -> None:
        positive = (
            "max_tilt_rad",
            "max_yaw_rad",
            "tilt_rate_rad_s",
            "yaw_rate_rad_s",
            "offset_rate_mps",
            "stale_after_s",
            "residual_ratio_bound",
            "residual_tau_s",
            "sawtooth_s",
            "mass_static_s",
            "mass_rate_kg_s",
        )
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"correction.{name} must be a positive number, got {v!r}")
        if not 0.0 <= self.fade_start_s < self.stale_after_s:
            raise ValueError("correction: need 0 <= fade_start_s < stale_after_s")
        if self.attitude_tau_s < 0.0 or self.latency_s < 0.0:
            raise ValueError("correction: attitude_tau_s and latency_s must be >= 0")
        if self.mass_source not in MASS_SOURCES:
            raise ValueError(f"correction.mass_source must be one of {MASS_SOURCES}")
        if self.payload_thrust not in PAYLOAD_THRUST:
            raise ValueError(f"correction.payload_thrust must be one of {PAYLOAD_THRUST}")
        if not (math.isfinite(self.payload_correction_s) and self.payload_correction_s >= 0.0):
            raise ValueError("correction.payload_correction_s must be >= 0")
        if not (math.isfinite(self.payload_from_thrust_s) and self.payload_from_thrust_s > 0.0):
            raise ValueError("correction.payload_from_thrust_s must be positive")
        if not (
            math.isfinite(self.payload_from_thrust_min_kg) and self.payload_from_thrust_min_kg >= 0
        ):
            raise ValueError("correction.payload_from_thrust_min_kg must be >= 0")
        loop = ("yaw_tau_s", "rate_bandwidth_rad_s", "rate_integral_limit_nm")
        for name in loop:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"correction.{name} must be a positive number, got {v!r}")
        if not (math.isfinite(self.rate_integral_gain) and self.rate_integral_gain >= 0.0):
            raise ValueError("correction.rate_integral_gain must be >= 0")
        for name in ("uav_jxx_kgm2", "uav_jyy_kgm2", "uav_jzz_kgm2"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and (math.isnan(v) or 0.0 < v < math.inf)):
                raise ValueError(f"correction.{name} must be positive (or NaN: unknown)")
        if not (math.isfinite(self.torque_lead_s) and self.torque_lead_s >= 0.0):
            raise ValueError("correction.torque_lead_s must be >= 0")
        if not (math.isfinite(self.residual_baseline_max) and self.residual_baseline_max >= 1.0):
            raise ValueError("correction.residual_baseline_max must be >= 1")
        if not (math.isfinite(self.motor_time_constant_s) and self.motor_time_constant_s >= 0.0):
            raise ValueError("correction.motor_time_constant_s must be >= 0")
        if self.autopilot not in AUTOPILOTS:
            raise ValueError(f"correction.autopilot must be one of {AUTOPILOTS}")
        for name, value in self.autopilot_params:
            if not (isinstance(name, str) and isinstance(value, float) and math.isfinite(value)):
                raise ValueError("correction.autopilot_params: names with finite numbers")
        if self.yaw_method not in YAW_METHODS:
            raise ValueError(f"correction.yaw_method must be one of {YAW_METHODS}")
        masses = (("uav_mass_kg", "positive"), ("arm_mass_kg", ">= 0"), ("payload_kg", ">= 0"))
        for name, rule in masses:
            v = getattr(self, name)
            ok = isinstance(v, int | float) and (
                math.isnan(v) or (0.0 < v < math.inf if rule == "positive" else 0.0 <= v < math.inf)
            )
            if not ok:
                raise ValueError(f"correction.{name} must be {rule} (or NaN: unknown)")
        if self.sawtooth_onset not in SAWTOOTH_ONSETS:
            raise ValueError(f"correction.sawtooth_onset must be one of {SAWTOOTH_ONSETS}")
        for name in ("thesis_model", "mirrored_model", "yaw_model"):
            if getattr(self, name) not in MODEL_CHOICES:
                raise ValueError(f"correction.{name} must be one of {MODEL_CHOICES}")

    def with_arm(self, arm: ArmParams) -> CorrectionConfig:
        """Fill the arm and payload masses left unknown from the ``[arm]`` parameters."""
        return replace(
            self,
            arm_mass_kg=self.arm_mass_kg
            if math.isfinite(self.arm_mass_kg)
            else arm.m1_kg + arm.m2_kg,
            payload_kg=self.payload_kg if math.isfinite(self.payload_kg) else arm.m3_kg,
        )


def correction_config_from_table(table: Mapping[str, Any]) -> CorrectionConfig:
    """Build a :class:`CorrectionConfig` from a ``[correction]`` table.

    Raises
    ------
    ValueError
        On an unknown key or an out-of-range value.
    """
    defaults = CorrectionConfig()
    known = {f.name for f in fields(CorrectionConfig)}
    unknown = sorted(set(table) - known)
    if unknown:
        raise ValueError(f"correction: unknown key(s) {', '.join(unknown)}")
    values = {key: _typed(key, value, getattr(defaults, key)) for key, value in table.items()}
    return replace(defaults, **values)


def _typed(key: str, value: Any, default: Any) -> Any:
    """Check ``value`` against the kind of the field's default (numbers become floats)."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValueError(f"correction.{key}: expected true or false, got {value!r}")
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ValueError(f"correction.{key}: expected text, got {value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, Mapping):
            raise ValueError(f"correction.{key}: expected a table of numbers, got {value!r}")
        pairs = []
        for name, v in value.items():
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"correction.{key}.{name}: expected a number, got {v!r}")
            pairs.append((str(name), float(v)))
        return tuple(sorted(pairs))
    # float fields, and the optional ones (default None: a number when given)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"correction.{key}: expected a number, got {value!r}")
    return float(value)
