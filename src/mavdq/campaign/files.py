"""A campaign on disk: ``campaign.csv`` (one row per flight, for spreadsheets and pandas)
and ``campaign.json`` (the same rows with the plan and how it ran).

Both round-trip bit for bit: floats are written as Python's shortest exact repr, a
missing number (a flight that failed, an axis no criterion covers) as an empty CSV cell
and a JSON ``null``. ``mavdq compare --from DIR`` and ``mavdq report DIR`` read them
back; the JSON when it is there, else the CSV.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mavdq.campaign.run import COLUMNS, Row, RowValue, column_type
from mavdq.errors import UserError

CSV_NAME = "campaign.csv"
JSON_NAME = "campaign.json"
FORMAT = "mavdq-campaign"
VERSION = 1


@dataclass
class Campaign:
    """The rows of a campaign, what it planned and how it ran."""

    rows: list[Row]
    plan: dict[str, Any] = field(default_factory=dict)
    """:meth:`CampaignPlan.describe`"""
    run: dict[str, Any] = field(default_factory=dict)
    """workers or cluster, wall time, mavdq version"""


def incomplete(campaign: Campaign) -> str:
    """What a campaign stopped before its end lacks, in one line ("" when it is whole):
    ``mavdq compare`` keeps the flights flown before a Ctrl-C, with ``run.complete``
    false, and a table of them alone would read as the whole campaign."""
    if campaign.run.get("complete", True) is not False:
        return ""
    plan = campaign.plan
    flown = {(r["mission"], r["controller"], r["scenario"], r["seed"]) for r in campaign.rows}
    planned_flights = itertools.product(
        plan.get("missions", {}), plan.get("controllers", ()), plan.get("scenarios", ()),
        plan.get("seeds", ()),
    )  # fmt: skip
    missing: dict[tuple[str, str, str], int] = {}
    for mission, controller, scenario, seed in planned_flights:
        if (mission, controller, scenario, seed) not in flown:
            key = (mission, controller, scenario)
            missing[key] = missing.get(key, 0) + 1
    planned = campaign.run.get("planned", "?")
    text = f"an incomplete campaign: {len(campaign.rows)} of {planned} planned flights (stopped)"
    if missing:
        text += "; not flown: " + ", ".join(
            f"{m} · {c} · {s} ({n} seed{'s' if n != 1 else ''})" for (m, c, s), n in missing.items()
        )
    return text


def is_campaign(folder: Path) -> bool:
    """A folder ``mavdq compare --out`` wrote."""
    return (folder / JSON_NAME).is_file() or (folder / CSV_NAME).is_file()


def write(folder: Path, campaign: Campaign) -> tuple[Path, Path]:
    """Write both files into ``folder`` (made if need be); their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    csv_path, json_path = folder / CSV_NAME, folder / JSON_NAME
    with csv_path.open("w", encoding="utf-8", newline="") as out:
        writer = csv.writer(out)
        writer.writerow(COLUMNS)
        for row in campaign.rows:
            writer.writerow([_cell(row.get(name, math.nan)) for name in COLUMNS])
    document = {
        "format": FORMAT,
        "version": VERSION,
        "plan": campaign.plan,
        "run": campaign.run,
        "columns": list(COLUMNS),
        "rows": [{name: _json_value(row.get(name, math.nan)) for name in COLUMNS}
                 for row in campaign.rows],
    }  # fmt: skip
    json_path.write_text(json.dumps(document, indent=1, allow_nan=False) + "\n", "utf-8")
    return csv_path, json_path


def read(folder: Path) -> Campaign:
    """The campaign in ``folder``; a UserError (exit 2) when there is none or it is not one."""
    json_path, csv_path = folder / JSON_NAME, folder / CSV_NAME
    try:
        campaign = None
        if json_path.is_file():
            campaign = _read_json(json_path)
        elif csv_path.is_file():
            campaign = Campaign(_read_csv(csv_path))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"{folder}: not a campaign mavdq can read ({exc})") from None
    if campaign is not None:
        if not campaign.rows:
            raise UserError(f"{folder}: a campaign without a single flight")
        return campaign
    raise UserError(f"{folder}: no {JSON_NAME} or {CSV_NAME} (written by mavdq compare --out)")


def _read_json(path: Path) -> Campaign:
    document = json.loads(path.read_text("utf-8"))
    if document.get("format") != FORMAT:
        raise ValueError(f"{path.name} is not a {FORMAT} file")
    rows = [_known(raw) for raw in document["rows"]]
    return Campaign(rows, document.get("plan", {}), document.get("run", {}))


def _read_csv(path: Path) -> list[Row]:
    with path.open(encoding="utf-8", newline="") as source:
        return [_known({name: _from_cell(name, text) for name, text in raw.items()
                        if name in COLUMNS}) for raw in csv.DictReader(source)]  # fmt: skip


IDENTITY = ("mission", "controller", "scenario", "seed", "error")
"""what every row must have: which flight it is, and whether it flew"""


def _known(raw: dict[str, Any]) -> Row:
    """The columns this mavdq knows, typed (a later version's extra columns are left out)."""
    missing = [name for name in IDENTITY if name not in raw]
    if missing:
        raise ValueError(f"a row without {', '.join(missing)}")
    return {name: _typed(name, raw[name]) for name in COLUMNS if name in raw}


def _cell(value: RowValue) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def _from_cell(name: str, text: str) -> object:
    kind = column_type(name)
    if kind is bool:
        return text == "true"
    if kind is float:
        return math.nan if text == "" else float(text)
    return int(text) if kind is int else text


def _json_value(value: RowValue) -> RowValue | None:
    return None if isinstance(value, float) and math.isnan(value) else value


def _typed(name: str, value: object) -> RowValue:
    kind = column_type(name)
    if value is None:
        if kind is not float:
            raise ValueError(f"column {name}: a missing value")
        return math.nan
    if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, kind):
        raise ValueError(f"column {name}: expected {kind.__name__}, got {value!r}")
    return value
