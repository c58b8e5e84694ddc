"""One row of the go / no-go table, and how to read a list of them.

A row is GO, WARN or NO-GO. WARN is a go with a caveat the pilot should read (a safety
trade-off, a degraded link): it never makes ``preflight`` exit 1 nor ``fly`` refuse,
but its ``fix`` says what to do about it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

Verdict = Literal["GO", "WARN", "NO-GO"]


@dataclass(frozen=True, slots=True)
class CheckResult:
    """One row of the table; ``fix`` is what to do when ``ok`` is false or ``warning`` true."""

    name: str
    ok: bool
    detail: str
    fix: str = ""
    values: Mapping[str, float | int | str | bool] = field(default_factory=dict)
    warning: bool = False
    """a go with a caveat (``ok`` stays true)"""

    def __post_init__(self) -> None:
        if self.warning and not self.ok:
            raise ValueError(f"{self.name}: a warning is a go with a caveat; a no-go is not one")

    @property
    def verdict(self) -> Verdict:
        if not self.ok:
            return "NO-GO"
        return "WARN" if self.warning else "GO"

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "ok": self.ok,
            "verdict": self.verdict.lower(),
            "detail": self.detail,
            "fix": self.fix,
            "values": dict(self.values),
        }


def all_go(results: list[CheckResult]) -> bool:
    """No row is a no-go (warnings included: they are goes)."""
    return all(r.ok for r in results)


def no_go(results: list[CheckResult]) -> list[CheckResult]:
    return [r for r in results if not r.ok]


def warnings(results: list[CheckResult]) -> list[CheckResult]:
    return [r for r in results if r.warning]
