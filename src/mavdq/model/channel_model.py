"""The nominal model of each channel, Eqs. 1-3: ``e' = A_i e + B_i (u_i + Δ_i)``.

Order 4 (x, y)::

    ξ''     = a0 ξ + a1 ξ' + b1 angle
    angle'' = a2 angle + a3 angle' + b2 u

Order 2 (yaw, height)::

    y'' = a0 y + a1 y' + b u

At rate level (DESIGN §2) the angle equation is the rate loop's first-order
lag, ``a2 = 0, a3 = -1/τ, b2 = 1/τ``, and height's input is thrust above hover,
``b_z = g / T_hover``. The conversion from the YAML's parameterisation happens
here and nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from mavdq.config.schema import ControllerConfig

GRAVITY = 9.80665  # m/s², standard gravity

ChannelName = Literal["x", "y", "yaw", "z"]
CHANNELS: tuple[ChannelName, ...] = ("x", "y", "yaw", "z")


@dataclass(frozen=True)
class ChannelModel:
    """One channel's nominal parameters in the paper's general form.

    ``a`` is ``(a0, a1, a2, a3)`` and ``b`` is ``(b1, b2)`` for order 4;
    ``a`` is ``(a0, a1)`` and ``b`` is ``(b,)`` for order 2.
    """

    name: ChannelName
    a: tuple[float, ...]
    b: tuple[float, ...]

    def __post_init__(self) -> None:
        if (len(self.a), len(self.b)) not in ((4, 2), (2, 1)):
            raise ValueError(f"channel {self.name}: a{self.a}, b{self.b} is neither order 4 nor 2")

    @property
    def order(self) -> int:
        return len(self.a)

    @property
    def input_gain(self) -> float:
        """``b1·b2`` (order 4) or ``b``: the numerator of ``G(p) = e_1/(u + Δ)``."""
        return float(np.prod(self.b))

    def A(self) -> np.ndarray:
        """``A_i`` of Eq. 3."""
        if self.order == 4:
            a0, a1, a2, a3 = self.a
            b1 = self.b[0]
            return np.array(
                [[0.0, 1.0, 0.0, 0.0], [a0, a1, b1, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, a2, a3]]
            )
        a0, a1 = self.a
        return np.array([[0.0, 1.0], [a0, a1]])

    def B(self) -> np.ndarray:
        """``B_i`` of Eq. 3 (column)."""
        column = np.zeros((self.order, 1))
        column[-1, 0] = self.b[-1]
        return column

    def denominator(self) -> np.ndarray:
        """Monic ``D(p)`` with ``G(p) = input_gain / D(p)``, highest power first.

        Order 2: ``p² - a1 p - a0``; order 4: ``(p² - a1 p - a0)(p² - a3 p - a2)``.
        """
        if self.order == 4:
            a0, a1, a2, a3 = self.a
            return np.polymul([1.0, -a1, -a0], [1.0, -a3, -a2])
        a0, a1 = self.a
        return np.array([1.0, -a1, -a0])


def channel_models(config: ControllerConfig) -> dict[ChannelName, ChannelModel]:
    """The four nominal models of a validated config, at its input level."""
    if config.input == "rate":
        rate = config.channels
        x, y, yaw, z = rate.x.model, rate.y.model, rate.yaw.model, rate.z.model
        return {
            "x": ChannelModel("x", (x.a0, x.a1, 0.0, -1.0 / x.tau), (x.b1, 1.0 / x.tau)),
            "y": ChannelModel("y", (y.a0, y.a1, 0.0, -1.0 / y.tau), (y.b1, 1.0 / y.tau)),
            "yaw": ChannelModel("yaw", (yaw.a0, -1.0 / yaw.tau), (1.0 / yaw.tau,)),
            "z": ChannelModel("z", (z.a0, z.a1), (GRAVITY / z.hover_thrust,)),
        }
    torque = config.channels
    tx, ty, tyaw, tz = torque.x.model, torque.y.model, torque.yaw.model, torque.z.model
    return {
        "x": ChannelModel("x", (tx.a0, tx.a1, tx.a2, tx.a3), (tx.b1, tx.b2)),
        "y": ChannelModel("y", (ty.a0, ty.a1, ty.a2, ty.a3), (ty.b1, ty.b2)),
        "yaw": ChannelModel("yaw", (tyaw.a0, tyaw.a1), (tyaw.b,)),
        "z": ChannelModel("z", (tz.a0, tz.a1), (tz.b,)),
    }
