"""The one pydantic base of every YAML file mavdq validates, and its common number types.

``StrictModel`` holds the rules every file shares:

* an unknown key is an error (a typo must not fall back to a default silently);
* a validated model is frozen (what a flight used is what was validated);
* NaN and inf are never a setting (a NaN gain, limit or timeout would pass every
  comparison);
* types are not coerced (``"1"`` is not a number).

Files whose YAML lists stand for tuples (the mock's plant and autopilot files) relax the
last rule only: their base sets ``model_config = LAX_TYPES``.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

PositiveFloat = Annotated[float, Field(gt=0.0)]
NonNegativeFloat = Annotated[float, Field(ge=0.0)]

LAX_TYPES = ConfigDict(strict=False)
"""Merged over StrictModel's config: lists become tuples, ints floats; the rest holds."""


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)
