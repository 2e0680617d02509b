"""The autopilots' signal filters on plain floats: first-order low-pass and 2nd-order Butterworth.

- :class:`LowPass`: ``y += alpha (x - y)`` with ``alpha = dt / (dt + 1 / (2 pi fc))``: PX4's
  ``AlphaFilter`` set by a cutoff, ArduPilot's ``calc_lowpass_alpha_dt`` (its PID filters and
  ``LowPassFilter``); a cutoff of 0 passes the input through.
- :class:`Butterworth2`: the second-order Butterworth low-pass of both autopilots
  (``math::LowPassFilter2p`` in PX4, ``LowPassFilter2p`` in ArduPilot): bilinear transform
  with the cutoff pre-warped, direct form II.
"""

from __future__ import annotations

import math


def lowpass_alpha(dt_s: float, cutoff_hz: float) -> float:
    """Return the first-order low-pass gain for one step (1 when the cutoff is 0: no filter)."""
    if cutoff_hz <= 0.0:
        return 1.0
    return dt_s / (dt_s + 1.0 / (2.0 * math.pi * cutoff_hz))


class LowPass:
    """First-order low-pass with a fixed step.

    Parameters
    ----------
    dt_s
        Step.
    cutoff_hz
        Cutoff frequency (0: no filtering).
    value
        Initial output.
    """

    def __init__(self, dt_s: float, cutoff_hz: float, value: float = 0.0) -> None:
        self.alpha = lowpass_alpha(dt_s, cutoff_hz)
        self.value = value

    def update(self, x: float) -> float:
        """Filter one sample and return the output."""
        self.value += self.alpha * (x - self.value)
        return self.value

    def reset(self, value: float) -> None:
        """Set the output (and state) to ``value``."""
        self.value = value


class Butterworth2:
    """Second-order Butterworth low-pass at a fixed sample rate.

    Parameters
    ----------
    sample_hz
        Sample rate.
    cutoff_hz
        Cutoff frequency (0 or at/above Nyquist: no filtering).
    value
        Initial (steady) output.
    """

    def __init__(self, sample_hz: float, cutoff_hz: float, value: float = 0.0) -> None:
        self.passthrough = cutoff_hz <= 0.0 or cutoff_hz >= 0.5 * sample_hz
        if self.passthrough:
            self.b0 = 1.0
            self.b1 = self.b2 = self.a1 = self.a2 = 0.0
        else:
            ohm = math.tan(math.pi * cutoff_hz / sample_hz)
            k = 2.0 * math.cos(math.pi / 4.0) * ohm
            c = 1.0 + k + ohm * ohm
            self.b0 = ohm * ohm / c
            self.b1 = 2.0 * self.b0
            self.b2 = self.b0
            self.a1 = 2.0 * (ohm * ohm - 1.0) / c
            self.a2 = (1.0 - k + ohm * ohm) / c
        self._d1 = 0.0
        self._d2 = 0.0
        self.value = value
        self.reset(value)

    def reset(self, value: float) -> None:
        """Start in steady state at ``value``."""
        self.value = value
        if self.passthrough:
            return
        d = value / (self.b0 + self.b1 + self.b2)
        self._d1 = d
        self._d2 = d

    def update(self, x: float) -> float:
        """Filter one sample and return the output."""
        if self.passthrough:
            self.value = x
            return x
        d0 = x - self._d1 * self.a1 - self._d2 * self.a2
        y = d0 * self.b0 + self._d1 * self.b1 + self._d2 * self.b2
        self._d2 = self._d1
        self._d1 = d0
        self.value = y
        return y


class Butterworth2x3:
    """Three :class:`Butterworth2` with one cutoff filtering a 3-vector (one call per sample).

    The same arithmetic per axis as :class:`Butterworth2`; one call instead of three for the
    autopilots' gyro filters, which run at every rate-loop step.

    Parameters
    ----------
    sample_hz
        Sample rate.
    cutoff_hz
        Cutoff frequency (0 or at/above Nyquist: no filtering).
    value
        Initial (steady) output, every axis.
    """

    def __init__(self, sample_hz: float, cutoff_hz: float, value: float = 0.0) -> None:
        one = Butterworth2(sample_hz, cutoff_hz, value)
        self.passthrough = one.passthrough
        self.b0, self.b1, self.b2, self.a1, self.a2 = one.b0, one.b1, one.b2, one.a1, one.a2
        d = one._d1
        self._d1 = (d, d, d)
        self._d2 = (d, d, d)
        self.value = (value, value, value)

    def update(self, x: tuple[float, float, float]) -> tuple[float, float, float]:
        """Filter one sample of each axis and return the outputs."""
        if self.passthrough:
            self.value = x
            return x
        a1, a2, b0, b1, b2 = self.a1, self.a2, self.b0, self.b1, self.b2
        p0, p1, p2 = self._d1
        q0, q1, q2 = self._d2
        d0 = x[0] - p0 * a1 - q0 * a2
        d1 = x[1] - p1 * a1 - q1 * a2
        d2 = x[2] - p2 * a1 - q2 * a2
        y = (
            d0 * b0 + p0 * b1 + q0 * b2,
            d1 * b0 + p1 * b1 + q1 * b2,
            d2 * b0 + p2 * b1 + q2 * b2,
        )
        self._d2 = (p0, p1, p2)
        self._d1 = (d0, d1, d2)
        self.value = y
        return y
