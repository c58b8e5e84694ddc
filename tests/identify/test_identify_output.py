"""The config ``mavdq identify`` writes: the input's text with the fitted model numbers."""

from __future__ import annotations

from pathlib import Path

import yaml

from mavdq.config import load_controller_config
from mavdq.identify.output import config_text

REPO = Path(__file__).resolve().parents[2]
X650 = REPO / "configs" / "x650.yaml"
FITTED = {"x": {"tau": 0.0405, "delay_s": 0.0472, "b1": 9.686}}


def _channels(text: str) -> dict:
    return yaml.safe_load(text)["channels"]


def test_a_comment_on_a_channels_line_does_not_move_the_values_to_the_next_channel(
    tmp_path: Path,
) -> None:
    base = tmp_path / "commented.yaml"
    base.write_text(X650.read_text().replace("\n  y:\n", "\n  y:    # lateral (roll)\n", 1))
    assert "  y:    # lateral (roll)" in base.read_text()
    before = _channels(base.read_text())
    text = config_text(base, FITTED, "# fitted\n", tmp_path / "out.yaml")
    after = _channels(text)
    assert after["y"]["model"] == before["y"]["model"]  # y was not fitted
    assert after["x"]["model"] == {**before["x"]["model"], **FITTED["x"]}
    assert "  y:    # lateral (roll)" in text  # edited in place: the comments are kept


def test_an_extends_path_is_rewritten_for_the_folder_the_config_goes_to(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text(X650.read_text())
    (tmp_path / "sub").mkdir()
    variant = tmp_path / "sub" / "variant.yaml"
    variant.write_text(
        "extends: ../base.yaml\n"
        "name: variant\n"
        "channels:\n"
        "  x:\n"
        "    model: {a0: 0.0, a1: 0.0, b1: 9.81, tau: 0.06}\n"
    )
    out = tmp_path / "out" / "deeper" / "fitted.yaml"
    out.parent.mkdir(parents=True)
    out.write_text(config_text(variant, FITTED, "# fitted\n", out))
    assert yaml.safe_load(out.read_text())["extends"] == "../../base.yaml"
    config = load_controller_config(out)
    assert config.channels.x.model.tau == 0.0405
    assert (
        config.channels.z.model.hover_thrust
        == load_controller_config(X650).channels.z.model.hover_thrust
    )


def test_an_extends_that_names_a_shipped_config_is_kept(tmp_path: Path) -> None:
    """``extends: x650.yaml`` with no such file beside it names the shipped config, which
    resolves from the written file's folder too: rewritten as a path, it named nothing."""
    (tmp_path / "mine").mkdir()
    variant = tmp_path / "mine" / "variant.yaml"
    variant.write_text(
        "extends: x650.yaml\n"
        "name: variant\n"
        "channels:\n"
        "  x:\n"
        "    model: {a0: 0.0, a1: 0.0, b1: 9.81, tau: 0.06}\n"
    )
    out = tmp_path / "elsewhere" / "fitted.yaml"
    out.parent.mkdir()
    out.write_text(config_text(variant, FITTED, "# fitted\n", out))
    assert yaml.safe_load(out.read_text())["extends"] == "x650.yaml"
    assert load_controller_config(out).channels.x.model.tau == 0.0405
