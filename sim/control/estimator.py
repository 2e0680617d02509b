"""The flight controller's attitude estimate: a nonlinear complementary filter on the noisy IMU.

The structure of PX4's ``attitude_estimator_q`` (a Mahony-type filter; PX4's default estimator
is the EKF2, whose attitude behaves alike at this level): the attitude quaternion integrates the
gyro plus a correction rate; the correction turns the estimated up-direction toward the
accelerometer's (its specific force less the acceleration the velocity estimate shows,
ATT_ACC_COMP) with weight ATT_W_ACC, and the heading toward the heading aid's with weight
ATT_W_MAG; the gyro bias estimate integrates the correction (ATT_W_GYRO_BIAS, clamped to
ATT_BIAS_MAX) and is added to every gyro sample, also the rate loop's.

Inputs per update (at the attitude loop's rate): the mean gyro since the last update (rad/s,
body), the accelerometer's specific force (m/s^2, body), the heading aid's yaw (rad), and the
world-frame acceleration estimate to compensate. Output: ZYX Euler angles and the bias
estimate. The World starts the filter converged (the vehicle has been powered long enough
before take-off): on the heading aid's heading (the vehicle then truly faces the reference
less the aid's bias), the gyro bias known, so what a flight shows is its tracking, not its
start-up.
"""

from __future__ import annotations

import math

from uavarm.sim.physics.rotation import Vec3, euler_zyx, wrap_pi

Quat = tuple[float, float, float, float]


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """Quaternion (w, x, y, z) of ``Rz(yaw) Ry(pitch) Rx(roll)`` (body -> world)."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_to_matrix(q: Quat) -> tuple[float, ...]:
    """Row-major rotation matrix (body -> world) of a unit quaternion."""
    w, x, y, z = q
    return (
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
        2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y),
    )  # fmt: skip


class AttitudeEstimator:
    """Complementary filter (see the module docstring).

    Parameters
    ----------
    w_acc, w_heading, w_gyro_bias, bias_max_rad_s
        ATT_W_ACC, ATT_W_MAG (for the heading aid), ATT_W_GYRO_BIAS, ATT_BIAS_MAX.
    attitude_rad
        Initial (true) attitude.
    bias_rad_s
        Initial bias estimate (added to the gyro: the negative of the gyro's bias).
    """

    def __init__(
        self,
        w_acc: float,
        w_heading: float,
        w_gyro_bias: float,
        bias_max_rad_s: float,
        attitude_rad: Vec3 = (0.0, 0.0, 0.0),
        bias_rad_s: Vec3 = (0.0, 0.0, 0.0),
    ) -> None:
        self.w_acc = w_acc
        self.w_heading = w_heading
        self.w_gyro_bias = w_gyro_bias
        self.bias_max = bias_max_rad_s
        self.q: Quat = quat_from_euler(*attitude_rad)
        self.bias_rad_s: Vec3 = bias_rad_s
        self.attitude_rad: Vec3 = attitude_rad
        # The rotation matrix of ``q``, kept from the last update (the next one starts with it);
        # recomputed when ``q`` is another object.
        self._r_of: Quat | None = None
        self._r: tuple[float, ...] = ()

    def update(
        self,
        dt_s: float,
        gyro_b_rad_s: Vec3,
        accel_b_mps2: Vec3,
        heading_rad: float,
        accel_comp_w_mps2: Vec3 = (0.0, 0.0, 0.0),
    ) -> Vec3:
        """Advance by ``dt_s`` and return the estimated (roll, pitch, yaw)."""
        r = self._r if self._r_of is self.q else quat_to_matrix(self.q)
        # The world's up axis in body coordinates (third row of R).
        kx, ky, kz = r[6], r[7], r[8]
        cx = cy = cz = 0.0
        # Heading aid: a yaw error turns the estimate about the world's vertical.
        e_yaw = wrap_pi(heading_rad - math.atan2(r[3], r[0]))
        g = self.w_heading * e_yaw
        cx += kx * g
        cy += ky * g
        cz += kz * g
        # Accelerometer: specific force less the compensated acceleration (both in body).
        ax, ay, az = accel_comp_w_mps2
        fx = accel_b_mps2[0] - (r[0] * ax + r[3] * ay + r[6] * az)
        fy = accel_b_mps2[1] - (r[1] * ax + r[4] * ay + r[7] * az)
        fz = accel_b_mps2[2] - (r[2] * ax + r[5] * ay + r[8] * az)
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        if norm > 1e-6:
            mx, my, mz = fx / norm, fy / norm, fz / norm
            # measured x estimated: turns the estimate's up-direction toward the measured one.
            w = self.w_acc
            cx += w * (my * kz - mz * ky)
            cy += w * (mz * kx - mx * kz)
            cz += w * (mx * ky - my * kx)
        b = self.bias_rad_s
        lim = self.bias_max
        k = self.w_gyro_bias * dt_s
        # Each bias clamped to +-lim (min(max(v, -lim), lim), as comparisons).
        bx = b[0] + cx * k
        bx = -lim if bx < -lim else bx
        bx = lim if bx > lim else bx
        by = b[1] + cy * k
        by = -lim if by < -lim else by
        by = lim if by > lim else by
        bz = b[2] + cz * k
        bz = -lim if bz < -lim else bz
        bz = lim if bz > lim else bz
        self.bias_rad_s = (bx, by, bz)
        wx = gyro_b_rad_s[0] + bx + cx
        wy = gyro_b_rad_s[1] + by + cy
        wz = gyro_b_rad_s[2] + bz + cz
        q0, q1, q2, q3 = self.q
        h = 0.5 * dt_s
        n0 = q0 + h * (-q1 * wx - q2 * wy - q3 * wz)
        n1 = q1 + h * (q0 * wx + q2 * wz - q3 * wy)
        n2 = q2 + h * (q0 * wy - q1 * wz + q3 * wx)
        n3 = q3 + h * (q0 * wz + q1 * wy - q2 * wx)
        inv = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
        self.q = q = (n0 * inv, n1 * inv, n2 * inv, n3 * inv)
        m = quat_to_matrix(q)
        self._r_of, self._r = q, m
        self.attitude_rad = euler_zyx(m)  # type: ignore[arg-type]
        return self.attitude_rad

    def corrected_rate(self, gyro_b_rad_s: Vec3) -> Vec3:
        """Return a gyro sample with the bias estimate applied (what the rate loop uses)."""
        b = self.bias_rad_s
        return (gyro_b_rad_s[0] + b[0], gyro_b_rad_s[1] + b[1], gyro_b_rad_s[2] + b[2])
