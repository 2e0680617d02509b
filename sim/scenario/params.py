"""Parameters of the simulated multicopter, its controllers, sensors and the simulation itself.

SI units. The default vehicle is a hexacopter of the thesis's class (an F550-like frame with
battery and onboard computer, 2.6 kg without the arm); its inertia is computed from the
dimensions below, not typed in. Every default is stated here once and parsed from the
``[uav]``, ``[controller]``, ``[sensors]`` and ``[sim]`` tables by
:mod:`uavarm.sim.scenario.config`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

G_MPS2 = 9.81


@dataclass(frozen=True)
class UavParams:
    """The multicopter without the arm; frame B is z-up at its centre of mass."""

    mass_kg: float = 2.6
    rotor_count: int = 6
    rotor_radius_m: float = 0.275  # motor axis distance from B (550 mm diagonal)
    motor_mass_kg: float = 0.08  # motor, propeller, ESC
    boom_mass_kg: float = 0.03  # one arm tube, from hub_radius_m to rotor_radius_m
    hub_radius_m: float = 0.05
    # Central body (plates, battery, computer) as a solid box: width x depth x height.
    body_size_m: tuple[float, float, float] = (0.20, 0.20, 0.12)
    max_thrust_per_rotor_n: float = 10.0
    # Yaw torque per newton of rotor thrust (rotor drag coefficient, thesis eq. 20's c*r).
    yaw_torque_per_thrust_m: float = 0.016
    # First-order lag of the rotors' thrust and torque response.
    motor_time_constant_s: float = 0.03
    # Linear aerodynamic drag on the body, world frame (small: hover flight).
    drag_n_per_mps: float = 0.3
    start_altitude_m: float = 2.0

    @property
    def body_mass_kg(self) -> float:
        """Mass of the central box: what is left after motors and booms."""
        return self.mass_kg - self.rotor_count * (self.motor_mass_kg + self.boom_mass_kg)

    @property
    def inertia_kgm2(self) -> tuple[float, float, float]:
        """Principal inertia (Jxx, Jyy, Jzz) about B from the dimensions.

        Motors are point masses on a circle, booms thin rods from the hub to the motors, the
        central body a solid box. Rotors evenly spaced: Jxx = Jyy = Jzz_ring / 2 for the ring.
        """
        n = self.rotor_count
        r = self.rotor_radius_m
        r0 = self.hub_radius_m
        motors_z = n * self.motor_mass_kg * r * r
        # A thin rod from r0 to r about the hub axis: m (r^3 - r0^3) / (3 (r - r0)).
        boom_z = n * self.boom_mass_kg * (r**3 - r0**3) / (3.0 * (r - r0))
        w, d, h = self.body_size_m
        mb = self.body_mass_kg
        body_x = mb * (d * d + h * h) / 12.0
        body_y = mb * (w * w + h * h) / 12.0
        body_z = mb * (w * w + d * d) / 12.0
        ring_z = motors_z + boom_z
        return (body_x + ring_z / 2.0, body_y + ring_z / 2.0, body_z + ring_z)

    @property
    def max_thrust_n(self) -> float:
        """Total thrust with every rotor at full power."""
        return self.rotor_count * self.max_thrust_per_rotor_n


def rotor_torque_limits(uav: UavParams, hover_thrust_n: float) -> tuple[float, float, float]:
    """Largest roll, pitch and yaw torques the rotors can give around a hover thrust.

    Each rotor can move by the smaller of its headroom and its hover thrust; roll/pitch use
    the rotors' lever arms (the worse of the two axes), yaw the drag coefficient. Rotors sit
    at 360 (k + 1/2) / n degrees around z.
    """
    n = uav.rotor_count
    per_rotor = hover_thrust_n / n
    delta = max(0.0, min(per_rotor, uav.max_thrust_per_rotor_n - per_rotor))
    sum_x = 0.0
    sum_y = 0.0
    for k in range(n):
        a = 2.0 * math.pi * (k + 0.5) / n  # a hexacopter in 'x' layout
        sum_x += abs(uav.rotor_radius_m * math.sin(a))
        sum_y += abs(uav.rotor_radius_m * math.cos(a))
    lever = min(sum_x, sum_y)
    return (delta * lever, delta * lever, delta * n * uav.yaw_torque_per_thrust_m)


PROFILES = ("px4", "ardupilot", "stiff")
DEFAULT_PROFILE = "px4"


@dataclass(frozen=True)
class Px4Params:
    """PX4 v1.15 multicopter defaults (``[controller.px4]``; keys are the parameters, lowercase).

    Sources (PX4-Autopilot, the parameter definition files of the modules named; the v1.15
    values, unchanged from v1.12 where not said otherwise):

    - ``src/modules/mc_rate_control/mc_rate_control_params.c``: MC_ROLLRATE_P 0.15,
      MC_ROLLRATE_I 0.2, MC_ROLLRATE_D 0.003, MC_RR_INT_LIM 0.30, MC_ROLLRATE_FF 0,
      MC_ROLLRATE_K 1 (pitch the same: MC_PITCHRATE_*, MC_PR_INT_LIM), MC_YAWRATE_P 0.2,
      MC_YAWRATE_I 0.1, MC_YAWRATE_D 0, MC_YR_INT_LIM 0.30, MC_YAW_TQ_CUTOFF 2 Hz (added in
      v1.14; 0 disables it).
    - ``src/modules/mc_att_control/mc_att_control_params.c``: MC_ROLL_P 6.5, MC_PITCH_P 6.5
      (both 4.0 in releases after v1.15), MC_YAW_P 2.8, MC_YAW_WEIGHT 0.4, MC_ROLLRATE_MAX 220,
      MC_PITCHRATE_MAX 220, MC_YAWRATE_MAX 200 deg/s.
    - ``src/modules/mc_pos_control/multicopter_position_control_gain_params.c``: MPC_XY_P 0.95,
      MPC_XY_VEL_P_ACC 1.8, MPC_XY_VEL_I_ACC 0.4, MPC_XY_VEL_D_ACC 0.2, MPC_Z_P 1.0,
      MPC_Z_VEL_P_ACC 4.0, MPC_Z_VEL_I_ACC 2.0, MPC_Z_VEL_D_ACC 0.
    - ``src/modules/mc_pos_control/multicopter_position_control_limits_params.c`` and
      ``..._params.c``: MPC_TILTMAX_AIR 45 deg, MPC_THR_HOVER 0.5, MPC_THR_MIN 0.12,
      MPC_THR_MAX 1.0, MPC_THR_XY_MARG 0.3, MPC_XY_VEL_MAX 12 m/s, MPC_Z_VEL_MAX_UP 3 m/s,
      MPC_Z_VEL_MAX_DN 1.5 m/s, MPC_USE_HTE 1; the velocity-derivative (D-term) low-pass
      MPC_VELD_LP 5 Hz (the D term's acceleration input in this model).
    - ``src/modules/mc_hover_thrust_estimator/hover_thrust_estimator_params.c``: HTE_HT_NOISE
      0.0036, HTE_ACC_GATE 3, HTE_HT_ERR_INIT 0.1 (acceleration noise variance starts at 5 and
      is learnt within 1-400 (m/s^2)^2 over 2 s, residual low-pass 1 s: the EKF's constants).
    - ``src/modules/sensors/vehicle_angular_velocity/imu_gyro_parameters.c``: IMU_GYRO_CUTOFF
      40 Hz (30 Hz in v1.9-v1.13), IMU_DGYRO_CUTOFF 20 Hz (both second-order Butterworth).
    - ``src/lib/control_allocation`` (pseudo-inverse, sequential desaturation), MC_AIRMODE 0.

    Rate gains are normalized torque per rad/s; the N m per normalized unit follows from the
    airframe's allocation (:func:`px4_torque_units`). The rate loop runs at
    ``rate_loop_hz`` (PX4: the gyro rate, IMU_GYRO_RATEMAX 400 Hz by default; here the nearest
    divisor of the physics rate).
    """

    mc_roll_p: float = 6.5
    mc_pitch_p: float = 6.5
    mc_yaw_p: float = 2.8
    mc_yaw_weight: float = 0.4
    mc_rollrate_p: float = 0.15
    mc_rollrate_i: float = 0.2
    mc_rollrate_d: float = 0.003
    mc_rollrate_ff: float = 0.0
    mc_rollrate_k: float = 1.0
    mc_rr_int_lim: float = 0.3
    mc_pitchrate_p: float = 0.15
    mc_pitchrate_i: float = 0.2
    mc_pitchrate_d: float = 0.003
    mc_pitchrate_ff: float = 0.0
    mc_pitchrate_k: float = 1.0
    mc_pr_int_lim: float = 0.3
    mc_yawrate_p: float = 0.2
    mc_yawrate_i: float = 0.1
    mc_yawrate_d: float = 0.0
    mc_yawrate_ff: float = 0.0
    mc_yawrate_k: float = 1.0
    mc_yr_int_lim: float = 0.3
    mc_yaw_tq_cutoff: float = 2.0  # Hz; 0: off
    mc_rollrate_max: float = 220.0  # deg/s
    mc_pitchrate_max: float = 220.0
    mc_yawrate_max: float = 200.0
    mpc_xy_p: float = 0.95
    mpc_xy_vel_p_acc: float = 1.8
    mpc_xy_vel_i_acc: float = 0.4
    mpc_xy_vel_d_acc: float = 0.2
    mpc_z_p: float = 1.0
    mpc_z_vel_p_acc: float = 4.0
    mpc_z_vel_i_acc: float = 2.0
    mpc_z_vel_d_acc: float = 0.0
    mpc_tiltmax_air: float = 45.0  # deg
    mpc_thr_hover: float = 0.5
    mpc_thr_min: float = 0.12
    mpc_thr_max: float = 1.0
    mpc_thr_xy_marg: float = 0.3
    mpc_xy_vel_max: float = 12.0
    mpc_z_vel_max_up: float = 3.0
    mpc_z_vel_max_dn: float = 1.5
    mpc_veld_lp: float = 5.0  # Hz
    mpc_use_hte: bool = True
    hte_ht_noise: float = 0.0036
    hte_acc_gate: float = 3.0
    hte_ht_err_init: float = 0.1
    imu_gyro_cutoff: float = 40.0  # Hz
    imu_dgyro_cutoff: float = 20.0  # Hz
    rate_loop_hz: float = 500.0
    attitude_loop_hz: float = 250.0


@dataclass(frozen=True)
class ArduPilotParams:
    """ArduCopter 4.5 defaults (``[controller.ardupilot]``; keys are the parameters, lowercase).

    Sources (ArduPilot, Copter-4.5 branch):

    - ``libraries/AC_AttitudeControl/AC_AttitudeControl_Multi.h``: ATC_RAT_RLL_P/PIT_P 0.135,
      _I 0.135, _D 0.0036, _IMAX 0.5, _FLTT 20 Hz, _FLTE 0, _FLTD 20 Hz; ATC_RAT_YAW_P 0.18,
      _I 0.018, _D 0, _IMAX 0.5, _FLTT 20 Hz, _FLTE 2.5 Hz, _FLTD 20 Hz.
    - ``libraries/AC_AttitudeControl/AC_AttitudeControl.h/.cpp``: ATC_ANG_RLL_P/PIT_P/YAW_P 4.5,
      ATC_ACCEL_R_MAX/P_MAX 110000 cdeg/s^2, ATC_ACCEL_Y_MAX 27000 cdeg/s^2, ATC_INPUT_TC 0.15 s,
      ATC_RATE_FF_ENAB 1 (input shaping with the shaped rate fed forward), the angle loop's
      sqrt controller with half the acceleration limit, clamped to 40-720 deg/s^2 (roll/pitch)
      and 10-120 deg/s^2 (yaw).
    - ``libraries/AC_AttitudeControl/AC_PosControl.cpp``: PSC_POSXY_P 1.0, PSC_VELXY_P 2.0,
      PSC_VELXY_I 1.0, PSC_VELXY_D 0.5, PSC_VELXY_IMAX 1000 cm/s^2, PSC_VELXY_FLTE 5 Hz,
      PSC_VELXY_FLTD 5 Hz, PSC_POSZ_P 1.0, PSC_VELZ_P 5.0, PSC_ACCZ_P 0.5, PSC_ACCZ_I 1.0,
      PSC_ACCZ_IMAX 800 (per mille throttle), PSC_ACCZ_FLTE 20 Hz; the throttle low-pass
      POSCONTROL_THROTTLE_CUTOFF_FREQ 2 Hz; WPNAV_ACCEL 250 cm/s^2 and PILOT_ACCEL_Z 250 cm/s^2
      as the sqrt controllers' acceleration limits.
    - ``libraries/AP_Motors/AP_MotorsMulticopter.cpp``: MOT_THST_HOVER 0.35, MOT_HOVER_LEARN 2
      (learn and save; time constant AP_MOTORS_THST_HOVER_TC 10 s, limits 0.125-0.6875),
      MOT_YAW_HEADROOM 200 (per mille), MOT_THST_EXPO 0.65 (here matched to the rotors, so the
      throttle is linear in thrust); ``AP_MotorsMatrix.cpp``: roll, pitch and yaw factors
      normalized to +-0.5 per axis.
    - ``ArduCopter/Parameters.cpp``: ANGLE_MAX 3000 cdeg; ``libraries/AP_InertialSensor``:
      INS_GYRO_FILTER 20 Hz. Main loop SCHED_LOOP_RATE 400 Hz (here ``loop_hz``, the nearest
      divisor of the physics rate).
    """

    atc_ang_rll_p: float = 4.5
    atc_ang_pit_p: float = 4.5
    atc_ang_yaw_p: float = 4.5
    atc_accel_r_max: float = 110000.0  # cdeg/s^2
    atc_accel_p_max: float = 110000.0
    atc_accel_y_max: float = 27000.0
    atc_input_tc: float = 0.15  # s
    atc_rate_ff_enab: bool = True
    atc_rat_rll_p: float = 0.135
    atc_rat_rll_i: float = 0.135
    atc_rat_rll_d: float = 0.0036
    atc_rat_rll_imax: float = 0.5
    atc_rat_rll_fltt: float = 20.0  # Hz
    atc_rat_rll_flte: float = 0.0
    atc_rat_rll_fltd: float = 20.0
    atc_rat_pit_p: float = 0.135
    atc_rat_pit_i: float = 0.135
    atc_rat_pit_d: float = 0.0036
    atc_rat_pit_imax: float = 0.5
    atc_rat_pit_fltt: float = 20.0
    atc_rat_pit_flte: float = 0.0
    atc_rat_pit_fltd: float = 20.0
    atc_rat_yaw_p: float = 0.18
    atc_rat_yaw_i: float = 0.018
    atc_rat_yaw_d: float = 0.0
    atc_rat_yaw_imax: float = 0.5
    atc_rat_yaw_fltt: float = 20.0
    atc_rat_yaw_flte: float = 2.5
    atc_rat_yaw_fltd: float = 20.0
    psc_posxy_p: float = 1.0
    psc_velxy_p: float = 2.0
    psc_velxy_i: float = 1.0
    psc_velxy_d: float = 0.5
    psc_velxy_imax: float = 1000.0  # cm/s^2
    psc_velxy_flte: float = 5.0  # Hz
    psc_velxy_fltd: float = 5.0
    psc_posz_p: float = 1.0
    psc_velz_p: float = 5.0
    psc_accz_p: float = 0.5
    psc_accz_i: float = 1.0
    psc_accz_d: float = 0.0
    psc_accz_imax: float = 800.0  # per mille throttle
    psc_accz_flte: float = 20.0  # Hz
    wpnav_accel: float = 250.0  # cm/s^2
    pilot_accel_z: float = 250.0  # cm/s^2
    throttle_cutoff_hz: float = 2.0
    mot_thst_hover: float = 0.35
    mot_hover_learn: int = 2
    mot_yaw_headroom: float = 200.0  # per mille
    angle_max: float = 3000.0  # cdeg
    ins_gyro_filter: float = 20.0  # Hz
    loop_hz: float = 500.0


@dataclass(frozen=True)
class ControllerParams:
    """The flight stack: tracker, position controller, adder and attitude controller.

    ``profile`` picks the position and attitude controllers (``sim/control``): ``px4`` (PX4
    v1.15's structure and defaults, :class:`Px4Params`), ``ardupilot`` (ArduCopter 4.5's,
    :class:`ArduPilotParams`) or ``stiff`` (the MRS-style SE(3) controller and the stiff
    attitude loop this simulator had first, kept for comparison; its gains are the flat
    fields below). The tracker, the adder and the estimator are the same for every profile.

    Stiff: position controller (SE(3), Lee et al. style): desired force
    ``m (kp e + kv e_dot + ki int(e) + a_ref) + m g``. Attitude controller: angle P -> rate PI,
    with the rates and the torque limits stated. Chosen for a well-behaved hover, then left
    alone; far stiffer than any stock autopilot (see docs/autopilots.md).
    """

    profile: str = DEFAULT_PROFILE
    rate_hz: float = 100.0  # tracker and position controller
    # Stiff profile's position controller. Horizontal: natural frequency 1.73 rad/s, damping
    # 0.75; vertical: 2.83 rad/s, 0.88.
    kp_xy: float = 3.0
    kv_xy: float = 2.6
    ki_xy: float = 0.3
    kp_z: float = 8.0
    kv_z: float = 5.0
    ki_z: float = 1.0
    integral_limit_mps2: float = 2.0  # clamp of each integral term (as an acceleration)
    max_tilt_deg: float = 30.0
    # Mass the controllers use; NaN = the true total mass (UAV + arm + payload at start).
    # PX4 and ArduPilot use it as their hover thrust (MPC_THR_HOVER / MOT_THST_HOVER), which
    # they then keep learning.
    mass_kg: float = float("nan")
    # Tracker: reference filter time constant and limits (smooths position steps).
    tracker_time_constant_s: float = 0.8
    tracker_max_speed_mps: float = 2.0
    tracker_max_accel_mps2: float = 2.0
    # Stiff profile's attitude controller (inner loop on the flight controller board).
    attitude_rate_hz: float = 250.0
    attitude_time_constant_s: float = 0.09  # angle error -> rate command: 1 / kp_angle
    yaw_time_constant_s: float = 0.25
    rate_bandwidth_rad_s: float = 25.0  # rate loop: torque = J * bw * rate error + I
    rate_integral_gain: float = 2.0  # 1/s, relative to the proportional term
    rate_integral_limit_nm: float = 1.0
    max_rate_rad_s: float = 3.0
    max_yaw_rate_rad_s: float = 1.5
    # The attitude the inner loop flies on: "estimate" (sim/control/estimator.py) or "truth".
    # The stiff profile keeps the truth (and an unbiased gyro), as it always had, so its
    # figures stay comparable; px4 and ardupilot default to the estimate.
    attitude_source: str = ""
    # The attitude estimator (a nonlinear complementary filter, PX4's attitude_estimator_q:
    # src/modules/attitude_estimator_q/attitude_estimator_q_params.c): ATT_W_ACC 0.2,
    # ATT_W_MAG 0.1 (here the heading aid's weight), ATT_W_GYRO_BIAS 0.1, ATT_BIAS_MAX
    # 0.05 rad/s, ATT_ACC_COMP 1 (the accelerometer compensated by the velocity estimate's
    # derivative).
    att_w_acc: float = 0.2
    att_w_mag: float = 0.1
    att_w_gyro_bias: float = 0.1
    att_bias_max: float = 0.05
    att_acc_comp: bool = True
    px4: Px4Params = field(default_factory=Px4Params)
    ardupilot: ArduPilotParams = field(default_factory=ArduPilotParams)

    @property
    def uses_estimate(self) -> bool:
        """Tell whether the inner loop flies on the estimator's attitude (else the truth)."""
        if self.attitude_source:
            return self.attitude_source == "estimate"
        return self.profile != "stiff"

    @property
    def tilt_limit_deg(self) -> float:
        """The position controller's tilt limit of the profile (deg)."""
        if self.profile == "px4":
            return self.px4.mpc_tiltmax_air
        if self.profile == "ardupilot":
            return self.ardupilot.angle_max / 100.0
        return self.max_tilt_deg

    @property
    def inner_rate_hz(self) -> float:
        """Rate of the profile's rate loop (Hz)."""
        if self.profile == "px4":
            return self.px4.rate_loop_hz
        if self.profile == "ardupilot":
            return self.ardupilot.loop_hz
        return self.attitude_rate_hz

    @property
    def outer_attitude_rate_hz(self) -> float:
        """Rate of the profile's attitude (angle) loop and of the estimator (Hz)."""
        if self.profile == "px4":
            return self.px4.attitude_loop_hz
        if self.profile == "ardupilot":
            return self.ardupilot.loop_hz
        return self.attitude_rate_hz


@dataclass(frozen=True)
class SensorParams:
    """The 100 Hz state estimate (position, velocity, attitude) and the gyro feed."""

    rate_hz: float = 100.0
    position_noise_m: float = 0.003
    velocity_noise_mps: float = 0.01
    attitude_noise_rad: float = math.radians(0.2)
    # Constant biases: each run draws them once from N(0, sigma).
    position_bias_m: float = 0.002
    attitude_bias_rad: float = math.radians(0.1)
    # Each sample describes the state at t - delay, delay uniform in [min, max].
    delay_min_s: float = 0.005
    delay_max_s: float = 0.015
    # Angular-rate noise of the gyro, per sample at 250 Hz (density 4.5e-4 rad/s/sqrt(Hz));
    # sampled faster it is scaled to the same density.
    gyro_noise_rad_s: float = 0.005
    # The IMU and heading aid of the onboard attitude estimator (sim/control/estimator.py; profiles
    # flying on the estimate only). A per-run gyro bias (sigma per axis; a calibrated MEMS
    # gyro's 0.2 deg/s), the accelerometer's white noise per estimator sample, and a heading
    # aid (motion capture, vision or dual-antenna GNSS heading) with white noise and a per-run
    # bias. A magnetometer's 1-3 deg heading bias would offset every method's yaw equally.
    gyro_bias_rad_s: float = 0.0035
    accel_noise_mps2: float = 0.05
    heading_noise_rad: float = math.radians(0.5)
    heading_bias_rad: float = math.radians(0.1)
    # The attitude loop reads the estimate this much after the IMU samples it comes from
    # (sampling, transfer and the estimator's output step).
    estimator_delay_s: float = 0.004


@dataclass(frozen=True)
class SimParams:
    """Simulation rates and engine settings."""

    physics_rate_hz: float = 500.0
    pymunk_iterations: int = 20  # 10 loses the 2 % wrench agreement (F_z: 2.2 %)
    # Servo register sync (Torque Enable, limits, gains in; Present values and Shutdown out);
    # the servo controllers run at the physics rate. Bus instructions and physics-only goal
    # writes reach the servo at once; bus reads always see fresh registers.
    servo_sync_hz: float = 20.0
    # Goal-register writes of the physics-only "firmware" (the real one streams >= 400 Hz).
    goal_rate_hz: float = 250.0
    # Joint moves without a stated duration: trapezoid with these limits (joint frame).
    joint_max_speed_rad_s: float = 1.5
    joint_max_accel_rad_s2: float = 6.0
    # Start the run in a trimmed hover (no start-up transient).
    start_trimmed: bool = True
    # Present Load noise of the virtual XL-320s, register units (0.1 % of stall), one draw
    # per register refresh: the register is the servo's estimate from its motor current, not
    # a torque sensor (the e-manual gives no figure; 5 units is 2 mN m at the horn).
    servo_load_noise_units: float = 5.0
    # The firmware's payload_source (protocol/schema.toml): "configured" (what it is told),
    # "estimated" or "estimated_when_confident" (its online estimate from joint 2's load).
    payload_source: str = "configured"
    # How long before a pick-up or release the host tells the firmware (PAYLOAD_EVENT at the
    # event's time): a gripper the host commands is known ahead. 0: told when it happens.
    payload_notice_s: float = 1.0
