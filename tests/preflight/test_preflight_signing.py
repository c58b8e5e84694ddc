"""``mavdq preflight --signing-key``: a signed autopilot checked as ``fly`` would fly it."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
from preflight_helpers import REPO, Sim, run_preflight

pytestmark = pytest.mark.realtime  # `mavdq sim` and `mavdq preflight` as processes

MEASURE = ("--measure", "0.5", "--wait", "10")


def _key(tmp_path: Path, text: str = "correct horse battery staple") -> Path:
    path = tmp_path / "vehicle.key"
    path.write_text(text + "\n")
    return path


def _quick_target(mutated_config: Callable[..., Path]) -> tuple[str, str]:
    """--config with a 3 s wait for HEARTBEAT: where nothing is heard, say so sooner."""

    def shorter(data: dict) -> None:
        data["link"]["target_timeout_s"] = 3.0

    return ("--config", str(mutated_config("x650.yaml", shorter)))


def _report(proc) -> dict:
    assert "Traceback" not in proc.stderr, proc.stderr
    return json.loads(proc.stdout)


def test_a_signed_autopilot_with_its_key_is_all_go(sim: Callable[..., Sim], tmp_path: Path) -> None:
    key = _key(tmp_path)
    s = sim("px4", None, "--signing-key", str(key))
    proc = run_preflight("--connect", s.url, "--signing-key", str(key), "--json", *MEASURE)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = _report(proc)
    assert report["go"] and report["signed"]
    signing = report["checks"][-1]
    assert signing["name"] == "MAVLink signing" and signing["ok"]
    assert signing["values"]["bad_signatures"] == signing["values"]["unsigned_rejected"] == 0


def test_a_signed_autopilot_without_the_key_names_the_cause_first(
    sim: Callable[..., Sim], tmp_path: Path, mutated_config: Callable[..., Path]
) -> None:
    def impatient(data: dict) -> None:  # nothing we send is heard: give up sooner
        data["link"]["command"].update(timeout_s=0.3, retries=1)
        data["link"]["params"].update(timeout_s=0.3, retries=1)

    s = sim("px4", None, "--signing-key", str(_key(tmp_path)))
    config = ("--config", str(mutated_config("x650.yaml", impatient)))
    # No request is heard either, so no reply ever comes (AUTOPILOT_VERSION, the
    # estimator's flags): wait 0.5 s for each, not the shipped 4 s.
    preflight = REPO / "configs" / "preflight.yaml"
    settings = yaml.safe_load(preflight.read_text())
    settings["preflight"]["reply_timeout_s"] = 0.5
    impatient_preflight = tmp_path / "preflight.yaml"
    impatient_preflight.write_text(yaml.safe_dump(settings))
    quick = ("--preflight-config", str(impatient_preflight))
    proc = run_preflight("--connect", s.url, "--json", *config, *quick, *MEASURE)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    first = _report(proc)["checks"][0]
    assert (first["name"], first["ok"]) == ("MAVLink signing", False)
    assert "the autopilot signs its messages" in first["detail"]
    assert "--signing-key FILE" in first["fix"]


def test_a_wrong_key_is_a_one_line_error(
    sim: Callable[..., Sim], tmp_path: Path, mutated_config: Callable[..., Path]
) -> None:
    s = sim("px4", None, "--signing-key", str(_key(tmp_path)))
    wrong = tmp_path / "wrong.key"
    wrong.write_text("not the vehicle's passphrase\n")
    args = ("--signing-key", str(wrong), *_quick_target(mutated_config), *MEASURE)
    proc = run_preflight("--connect", s.url, *args)
    assert proc.returncode == 2, proc.stdout + proc.stderr  # nothing it says can be trusted
    assert "wrong signature" in proc.stderr and "Traceback" not in proc.stderr


def test_a_key_against_an_unsigned_autopilot_is_a_one_line_error(
    sim: Callable[..., Sim], tmp_path: Path, mutated_config: Callable[..., Path]
) -> None:
    s = sim("px4")
    args = ("--signing-key", str(_key(tmp_path)), *_quick_target(mutated_config), *MEASURE)
    proc = run_preflight("--connect", s.url, *args)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("mavdq: error: ") and "Traceback" not in proc.stderr
    assert "unsigned messages were rejected" in lines[-1]


def test_a_missing_key_file_is_a_one_line_error(tmp_path: Path) -> None:
    proc = run_preflight("--connect", "udpin:127.0.0.1:9", "--signing-key", str(tmp_path / "no"))
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"mavdq: error: --signing-key {tmp_path / 'no'}: no such file"
