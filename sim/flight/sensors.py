"""State estimate at 100 Hz (noise, bias, random delay), the gyro feed and the estimator's IMU.

All randomness comes from one ``numpy.random.Generator`` (seeded by the run's seed), so a run
is deterministic for a seed. Each estimate sample describes the true state at ``t - d`` with
``d`` uniform in ``[delay_min_s, delay_max_s]`` (rounded to the physics step), plus a
constant bias drawn once per run and white noise. Noise is drawn in blocks (the numbers
for a seed are fixed; only the grouping of the draws is).
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from uavarm.sim.physics.rotation import Vec3
from uavarm.sim.scenario.params import SensorParams

# One physics-step snapshot: x, y, z, vx, vy, vz, roll, pitch, yaw.
Snapshot = tuple[float, float, float, float, float, float, float, float, float]

_BLOCK = 4096


@dataclass(frozen=True)
class StateEstimate:
    """One estimate sample: published at ``t_s``, describing the state at ``stamp_s``."""

    t_s: float
    stamp_s: float
    pos_w_m: Vec3
    vel_w_mps: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float

    @property
    def attitude_rad(self) -> Vec3:
        """(roll, pitch, yaw)."""
        return (self.roll_rad, self.pitch_rad, self.yaw_rad)


class Sensors:
    """Keeps a short history of the truth and makes noisy, delayed samples of it.

    Parameters
    ----------
    params
        Noise, bias and delay settings.
    dt_s
        Physics step (the history's resolution).
    rng
        The run's random generator.
    """

    def __init__(self, params: SensorParams, dt_s: float, rng: np.random.Generator) -> None:
        if params.delay_min_s < 0.0 or params.delay_max_s < params.delay_min_s:
            raise ValueError("sensors: need 0 <= delay_min_s <= delay_max_s")
        self.p = params
        self.dt_s = dt_s
        self.rng = rng
        self._max_lag = math.ceil(params.delay_max_s / dt_s) + 1
        self._hist: collections.deque[Snapshot] = collections.deque(maxlen=self._max_lag + 1)
        pb = params.position_bias_m
        ab = params.attitude_bias_rad
        b = rng.normal(0.0, 1.0, 6).tolist()
        self.position_bias_w_m = (pb * b[0], pb * b[1], pb * b[2])
        self.attitude_bias_rad = (ab * b[3], ab * b[4], ab * b[5])
        self._gyro: list[float] = []
        self._gyro_i = 0
        # The onboard estimator's IMU (enable_imu): off for the profiles that fly on the truth.
        self.attitude_from_estimator = False
        self._imu_rng: np.random.Generator | None = None
        self.gyro_bias_b_rad_s: Vec3 = (0.0, 0.0, 0.0)
        self.heading_bias_rad = 0.0
        self._imu: list[float] = []
        self._imu_i = 0
        self._sample_noise: list[list[float]] = []
        self._delays: list[float] = []
        self._sample_i = 0

    def record(self, snap: Snapshot) -> None:
        """Store the truth after a physics step."""
        self._hist.append(snap)

    def sample(self, t_s: float) -> StateEstimate:
        """Make the estimate sample published now."""
        p = self.p
        if self._sample_i >= len(self._sample_noise):
            # Draw in blocks: one delay and nine unit normals per sample.
            self._sample_noise = self.rng.normal(0.0, 1.0, (_BLOCK // 8, 9)).tolist()
            self._delays = self.rng.uniform(p.delay_min_s, p.delay_max_s, _BLOCK // 8).tolist()
            self._sample_i = 0
        i = self._sample_i
        self._sample_i = i + 1
        d = self._delays[i]
        n = self._sample_noise[i]
        lag = min(round(d / self.dt_s), len(self._hist) - 1)
        s = self._hist[-1 - lag]
        pb, ab = self.position_bias_w_m, self.attitude_bias_rad
        pn, vn, an = p.position_noise_m, p.velocity_noise_mps, p.attitude_noise_rad
        if self.attitude_from_estimator:
            ab, an = (0.0, 0.0, 0.0), 0.0
        return StateEstimate(
            t_s,
            t_s - lag * self.dt_s,
            (s[0] + pb[0] + pn * n[0], s[1] + pb[1] + pn * n[1], s[2] + pb[2] + pn * n[2]),
            (s[3] + vn * n[3], s[4] + vn * n[4], s[5] + vn * n[5]),
            s[6] + ab[0] + an * n[6],
            s[7] + ab[1] + an * n[7],
            s[8] + ab[2] + an * n[8],
        )

    def enable_imu(self, rng: np.random.Generator) -> None:
        """Model the estimator's IMU from now on (its own generator: gyro bias, accel, heading).

        The 100 Hz estimate then takes its attitude from what :meth:`record` stored (the
        onboard estimator's output) without adding the attitude noise and bias to it.
        """
        p = self.p
        self._imu_rng = rng
        b = rng.normal(0.0, 1.0, 4).tolist()
        g = p.gyro_bias_rad_s
        self.gyro_bias_b_rad_s = (g * b[0], g * b[1], g * b[2])
        self.heading_bias_rad = p.heading_bias_rad * b[3]
        self.attitude_from_estimator = True

    def imu_noise(self) -> tuple[float, ...]:
        """Seven unit normals for one IMU sample (gyro 3, accelerometer 3, heading 1)."""
        if self._imu_rng is None:
            raise RuntimeError("sensors: enable_imu first")
        if self._imu_i + 7 > len(self._imu):
            self._imu = self._imu_rng.normal(0.0, 1.0, _BLOCK * 7).tolist()
            self._imu_i = 0
        i = self._imu_i
        self._imu_i = i + 7
        return tuple(self._imu[i : i + 7])

    def gyro_noise(self) -> Vec3:
        """Three gyro-noise values (rad/s) for one attitude-loop sample."""
        if self._gyro_i + 3 > len(self._gyro):
            self._gyro = self.rng.normal(0.0, self.p.gyro_noise_rad_s, _BLOCK * 3).tolist()
            self._gyro_i = 0
        i = self._gyro_i
        self._gyro_i = i + 3
        g = self._gyro
        return (g[i], g[i + 1], g[i + 2])
