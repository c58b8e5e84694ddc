"""The names of the controllers mavdq can fly, with no import of the controllers themselves.

``mavdq fly --help`` lists these without loading numpy or the controller code; the
registry (``mavdq.control.registry``) maps the same names to their factories, and a test
holds the two to the same set.
"""

from __future__ import annotations

CONTROLLER_NAMES: dict[str, str] = {
    "paper": "nominal feedback + robust compensator (Eqs. 5-10)",
    "nominal": "u_N alone (Eq. 6, u_R = 0)",
    "extended": "paper + a translational compensator against wind and biases (docs/extended.md)",
    "cascade": "PX4-style baseline: position P, velocity PID, attitude P (docs/cascade.md)",
}
"""name -> what it flies, as ``--controller`` shows it"""

DEFAULT_CONTROLLER = "paper"
