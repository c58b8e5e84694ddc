"""How a named config or mission is found (mavdq.config.loader.resolve_path): a path stays
a path, a bare name is a shipped file, and a copied mission still finds its config."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mavdq.config import loader
from mavdq.config.loader import resolve_path, shipped_folder, shipped_names
from mavdq.errors import ConfigError
from mavdq.mission import load_mission
from mavdq.mission.loader import mission_config_path

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def elsewhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty working folder outside the checkout."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_in_a_checkout_the_shipped_files_are_its_top_level_folders() -> None:
    assert shipped_folder("configs") == REPO / "configs"
    assert shipped_folder("missions") == REPO / "missions"
    assert "x650" in shipped_names("configs") and "hover" in shipped_names("missions")


def test_a_copy_inside_the_package_wins_over_the_checkout(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "data" / "configs").mkdir(parents=True)
    monkeypatch.setattr(loader.importlib.resources, "files", lambda package: tmp_path)
    assert shipped_folder("configs") == tmp_path / "data" / "configs"


@pytest.mark.parametrize("name", ["hover", "hover.yaml"])
def test_a_bare_mission_name_is_the_shipped_mission(name: str, elsewhere: Path) -> None:
    assert resolve_path(name, "missions") == REPO / "missions" / "hover.yaml"


@pytest.mark.parametrize("name", ["x650", "x650.yaml", "configs/x650.yaml"])
def test_a_config_name_or_the_default_form_is_the_shipped_config(
    name: str, elsewhere: Path
) -> None:
    assert resolve_path(name) == REPO / "configs" / "x650.yaml"


def test_an_existing_file_wins_over_a_bare_name(elsewhere: Path) -> None:
    (elsewhere / "hover").write_text("name: mine\n")
    assert resolve_path("hover", "missions") == Path("hover")


def test_a_path_the_user_gives_stays_a_path(elsewhere: Path) -> None:
    assert resolve_path("mine/hover.yaml", "missions") == Path("mine/hover.yaml")
    assert resolve_path(elsewhere / "x650.yaml") == elsewhere / "x650.yaml"


def test_a_bare_name_that_matches_nothing_is_one_line_listing_the_shipped_names(
    elsewhere: Path,
) -> None:
    with pytest.raises(ConfigError) as error:
        resolve_path("hovr", "missions")
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith("hovr: no such file, nor a shipped mission of that name")
    assert "circle, hover, step_x" in message


def test_a_mission_copied_out_of_missions_still_finds_its_config(elsewhere: Path) -> None:
    copy = elsewhere / "hover.yaml"
    copy.write_text((REPO / "missions" / "hover.yaml").read_text())
    mission = load_mission(copy)
    assert mission.config == "../configs/x650.yaml"
    assert mission_config_path(copy, mission) == REPO / "configs" / "x650.yaml"


def test_a_config_beside_the_mission_wins_over_the_shipped_one(elsewhere: Path) -> None:
    (elsewhere / "configs").mkdir()
    own = elsewhere / "configs" / "x650.yaml"
    own.write_text((REPO / "configs" / "x650.yaml").read_text())
    mission_dir = elsewhere / "missions"
    mission_dir.mkdir()
    copy = mission_dir / "hover.yaml"
    copy.write_text((REPO / "missions" / "hover.yaml").read_text())
    assert mission_config_path(copy, load_mission(copy)) == own


@pytest.mark.realtime
def test_fly_and_analyze_take_shipped_names_from_an_empty_folder(elsewhere: Path) -> None:
    def mavdq(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "mavdq", *args],
            cwd=elsewhere,
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )

    flown = mavdq("fly", "hover", "--config", "x650", "--quiet")
    assert flown.returncode == 0, flown.stderr
    assert "PASSED" in flown.stdout
    analysed = mavdq("analyze", "paper-table1", "--json")
    assert analysed.returncode == 0, analysed.stderr
    missing = mavdq("fly", "hovr")
    assert missing.returncode == 2
    assert missing.stderr.startswith("mavdq: error: hovr: no such file, nor a shipped mission")
