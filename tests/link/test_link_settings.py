"""The ``link:`` config section: validated, with one-line errors naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from link_peer import SETTINGS_FILE

from mavdq.errors import ConfigError
from mavdq.link import load_link_settings


def _write_variant(tmp_path: Path, edit: dict[str, object]) -> Path:
    data = yaml.safe_load(SETTINGS_FILE.read_text())
    for dotted, value in edit.items():
        *parents, leaf = dotted.split(".")
        node = data
        for key in parents:
            node = node[key]
        if value is None:
            del node[leaf]
        else:
            node[leaf] = value
    path = tmp_path / "variant.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_reads_the_link_section_and_ignores_the_rest() -> None:
    settings = load_link_settings(SETTINGS_FILE)
    assert settings.command.timeout_s == 0.15
    assert settings.command.retries == 2
    assert settings.px4.offboard_loss_timeout_max_s == 5.0
    assert settings.ardupilot.guided_mode == "GUIDED"


def test_a_config_written_before_mavdqs_own_id_was_a_setting_loads_as_a_ground_station(
    tmp_path: Path,
) -> None:
    path = _write_variant(tmp_path, {"link.system_id": None, "link.component_id": None})
    settings = load_link_settings(path)
    assert (settings.system_id, settings.component_id) == (255, 190)


@pytest.mark.parametrize(
    ("edit", "says"),
    [
        ({"link.command.timeout_s": None}, "link.command.timeout_s: missing required key"),
        ({"link.command.retries": 1.5}, "link.command.retries: "),
        ({"link.heartbeat_period_s": -1.0}, "link.heartbeat_period_s: "),
        ({"link.system_id": 0}, "link.system_id: "),
        ({"link.component_id": 256}, "link.component_id: "),
        ({"link.ardupilot.guided_mode": "LOITER"}, "link.ardupilot.guided_mode: "),
        (
            {"link.extra_knob": 3},
            "link.extra_knob: unknown key; expected one of: system_id, component_id, "
            "heartbeat_period_s",
        ),
    ],
)
def test_bad_values_name_file_and_key(tmp_path: Path, edit: dict[str, object], says: str) -> None:
    path = _write_variant(tmp_path, edit)
    with pytest.raises(ConfigError) as caught:
        load_link_settings(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ")
    assert says in message
    assert "\n" not in message


def test_a_file_without_a_link_section_says_so(tmp_path: Path) -> None:
    path = tmp_path / "bare.yaml"
    path.write_text("name: no-link\n")
    with pytest.raises(ConfigError, match=r"link: missing required key"):
        load_link_settings(path)
