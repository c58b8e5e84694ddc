"""External disturbances the plant sums each physics step: forces and wind velocity in NED.

- ``wind``: a constant force (N, NED).
- ``gust``: a 1-cosine force pulse, ``F_peak (1 − cos(2π (t − t0)/T)) / 2`` for
  ``t0 ≤ t ≤ t0 + T`` (the discrete gust shape of MIL-F-8785C §3.7.3); ``t0`` is the
  gust's ``start_s`` after its time base (the first arming, unless it says ``boot``).
- ``turbulence``: a Dryden-style wind *velocity* (m/s, NED) that acts through
  the airframe's linear drag. MIL-F-8785C gives per-axis spectra
  ``Φ(Ω) = σ² (2L/π) / (1 + (LΩ)²)`` for the longitudinal component (a first-order
  filter on white noise) and second-order forms for the other two; here every
  axis uses the first-order form, i.e. a Gauss–Markov process with correlation
  time ``L / V`` and standard deviation ``σ``, discretised exactly
  (``x ← a x + σ √(1 − a²) n``, ``a = exp(−V dt / L)``).

Mass/inertia error, centre-of-gravity offset and motor efficiency act on the
plant's own coefficients (see :mod:`mavdq.sim.physics.plant`), not here.
"""

from __future__ import annotations

import math

import numpy as np

from mavdq.sim.physics.params import Scenario

_NOISE_BLOCK = 4096  # normals drawn per numpy call: one call costs about as much as 1000 steps


class Disturbances:
    """Seeded disturbance generator; ``step`` is called once per physics step, in order."""

    __slots__ = (
        "_a",
        "_b",
        "_block",
        "_gust",
        "_gust_t0",
        "_index",
        "_rng",
        "_turb",
        "_wind",
        "active",
    )

    def __init__(self, scenario: Scenario, dt: float, rng: np.random.Generator) -> None:
        self._rng = rng
        self._wind = scenario.wind.force_ned_n
        self._gust = scenario.gust
        g = scenario.gust
        self._gust_t0 = g.start_s if g is not None and g.time_base == "boot" else math.inf
        """absolute start of the gust: known at the first arming for an ``armed`` time base"""
        turb = scenario.turbulence
        if turb is None:
            self._a = (0.0, 0.0, 0.0)
            self._b = (0.0, 0.0, 0.0)
        else:
            a = [math.exp(-turb.mean_wind_m_s * dt / length) for length in turb.length_scale_m]
            self._a = (a[0], a[1], a[2])
            b = [s * math.sqrt(1.0 - ai * ai) for s, ai in zip(turb.sigma_m_s, a, strict=True)]
            self._b = (b[0], b[1], b[2])
        self._turb = [0.0, 0.0, 0.0]
        self._block: list[list[float]] = []
        self._index = _NOISE_BLOCK
        self.active = turb is not None or self._gust is not None or any(self._wind)
        if turb is not None:  # start from the stationary distribution, not from calm
            self._turb = [float(v) for v in rng.standard_normal(3) * np.asarray(turb.sigma_m_s)]

    @property
    def turbulence_velocity_ned(self) -> tuple[float, float, float]:
        return (self._turb[0], self._turb[1], self._turb[2])

    def armed_at(self, t: float) -> None:
        """The first arming, at plant time ``t``: events timed from it are placed now."""
        g = self._gust
        if g is not None and g.time_base == "armed" and math.isinf(self._gust_t0):
            self._gust_t0 = t + g.start_s

    def force_at(self, t: float) -> tuple[float, float, float]:
        """Wind plus gust force (N, NED) at time ``t``."""
        fn, fe, fd = self._wind
        g = self._gust
        t0 = self._gust_t0
        if g is not None and t0 <= t <= t0 + g.duration_s:
            k = 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - t0) / g.duration_s))
            pn, pe, pd = g.peak_force_ned_n
            fn, fe, fd = fn + k * pn, fe + k * pe, fd + k * pd
        return (fn, fe, fd)

    def step(self, t: float) -> tuple[float, float, float, float, float, float]:
        """``(fn, fe, fd, wn, we, wd)``: force N and wind velocity m/s (NED) for this step."""
        fn, fe, fd = self.force_at(t)
        b = self._b
        if b[0] == 0.0 and b[1] == 0.0 and b[2] == 0.0:
            return (fn, fe, fd, 0.0, 0.0, 0.0)
        if self._index >= _NOISE_BLOCK:
            self._block = self._rng.standard_normal((_NOISE_BLOCK, 3)).tolist()
            self._index = 0
        n = self._block[self._index]
        self._index += 1
        a = self._a
        w = self._turb
        w[0] = a[0] * w[0] + b[0] * n[0]
        w[1] = a[1] * w[1] + b[1] * n[1]
        w[2] = a[2] * w[2] + b[2] * n[2]
        return (fn, fe, fd, w[0], w[1], w[2])
