"""Config validation (DESIGN §5): one line per class of mistake, naming file and key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mavdq.cli import main
from mavdq.config import load_controller_config
from mavdq.errors import ConfigError
from mavdq.model import channel_models


def test_shipped_configs_load(x650, paper) -> None:
    assert x650.input == "rate" and paper.input == "torque"
    assert x650.loop_rate_hz == 100


def test_paper_config_is_table1_exactly(paper) -> None:
    models = channel_models(paper)
    assert models["x"].a == (0.0, 0.0, 0.0, 0.0) and models["x"].b == (9.81, 9.7)
    assert models["y"].a == (0.0, 0.0, 0.0, 0.0) and models["y"].b == (9.81, 9.2)
    assert models["yaw"].a == (0.0, 0.0) and models["yaw"].b == (9.81,)
    assert models["z"].a == (0.0, 0.0) and models["z"].b == (9.81,)
    ch = paper.channels
    assert ch.x.K == [1, 3, 6, 2] and ch.y.K == [1, 3, 6, 2]
    assert ch.yaw.K == [5, 3] and ch.z.K == [2.5, 45]
    assert ch.x.f == ch.y.f == ch.yaw.f == ch.z.f == 1.0


def test_rate_level_parameterisation(x650) -> None:
    """DESIGN §2: a3 = -1/τ, b2 = 1/τ; yaw a1 = -1/τ_ψ; b_z = g/T_hover."""
    m = channel_models(x650)
    tau = x650.channels.x.model.tau
    assert m["x"].a[2:] == (0.0, -1.0 / tau) and m["x"].b[1] == pytest.approx(1.0 / tau)
    tau_yaw = x650.channels.yaw.model.tau
    assert m["yaw"].a[1] == pytest.approx(-1.0 / tau_yaw)
    assert m["z"].b[0] == pytest.approx(9.80665 / x650.channels.z.model.hover_thrust)


BAD_CASES = [
    # (name, mutation, key the message must name, words it must contain)
    (
        "unknown key",
        lambda d: d["channels"]["x"].update(gain=1.0),
        "channels.x.gain",
        "unknown key",
    ),
    ("missing key", lambda d: d["limits"].pop("thrust_max"), "limits.thrust_max", "missing"),
    ("wrong type", lambda d: d.update(loop_rate_hz="fast"), "loop_rate_hz", "expected a number"),
    (
        "bool is not a number",
        lambda d: d.update(loop_rate_hz=True),
        "loop_rate_hz",
        "expected a number",
    ),
    (
        "non-positive f",
        lambda d: d["channels"]["yaw"].update(f=0.0),
        "channels.yaw.f",
        "expected a number > 0",
    ),
    (
        "negative f",
        lambda d: d["channels"]["z"].update(f=-2.0),
        "channels.z.f",
        "expected a number > 0",
    ),
    (
        "gain vector too short",
        lambda d: d["channels"]["x"].update(K=[1.0, 2.0, 3.0]),
        "channels.x.K",
        "expected 4 numbers",
    ),
    (
        "gain vector too long",
        lambda d: d["channels"]["z"].update(K=[1.0, 2.0, 3.0]),
        "channels.z.K",
        "expected 2 numbers",
    ),
    (
        "non-Hurwitz A_iH",
        lambda d: d["channels"]["x"].update(K=[1.0, -3.0, 6.0, 2.0]),
        "channels.x.K",
        "not Hurwitz",
    ),
    (
        "non-Hurwitz second order",
        lambda d: d["channels"]["z"].update(K=[-0.3, 0.3]),
        "channels.z.K",
        "not Hurwitz",
    ),
    (
        "model of the other level",
        lambda d: d["channels"]["z"]["model"].update(b=3.0),
        "channels.z.model.b",
        "unknown key",
    ),
    (
        "PX4 offboard-loss bounds inverted",
        lambda d: d["link"]["px4"].update(offboard_loss_timeout_min_s=3.0),
        "link.px4",
        "offboard_loss_timeout_min_s 3 must not be above offboard_loss_timeout_max_s 2",
    ),
    (
        "ArduPilot guided-timeout bounds inverted",
        lambda d: d["link"]["ardupilot"].update(guided_timeout_max_s=0.1),
        "link.ardupilot",
        "guided_timeout_min_s 0.2 must not be above guided_timeout_max_s 0.1",
    ),
    ("unknown input level", lambda d: d.update(input="rates"), "input", "'rate' or 'torque'"),
    ("missing input level", lambda d: d.pop("input"), "input", "missing"),
    (
        "hover thrust out of range",
        lambda d: d["channels"]["z"]["model"].update(hover_thrust=1.5),
        "channels.z.model.hover_thrust",
        "expected a number < 1",
    ),
]


@pytest.mark.parametrize(
    ("case", "mutate", "key", "words"), BAD_CASES, ids=[c[0] for c in BAD_CASES]
)
def test_bad_config_is_one_clear_line(mutated_config, case, mutate, key, words) -> None:
    path = mutated_config("x650.yaml", mutate)
    with pytest.raises(ConfigError) as info:
        load_controller_config(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: {key}:"), message
    assert words in message, message


def test_paper_config_wrong_gain_length(mutated_config) -> None:
    path = mutated_config("paper-table1.yaml", lambda d: d["channels"]["yaw"].update(K=[5.0]))
    with pytest.raises(ConfigError, match=r"channels\.yaw\.K: expected 2 numbers"):
        load_controller_config(path)


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_controller_config(tmp_path / "absent.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: x\nchannels: [1, 2\n")
    with pytest.raises(ConfigError, match=r"broken\.yaml: line \d+: invalid YAML"):
        load_controller_config(broken)
    scalar = tmp_path / "scalar.yaml"
    scalar.write_text("42\n")
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_controller_config(scalar)


def test_every_shipped_file_parses_as_the_python_loader_parses_it() -> None:
    """The configs and missions are parsed by libyaml where PyYAML has it; the documents
    are the pure-Python safe loader's, and a mistake is told in the Python loader's words."""
    import yaml

    from mavdq.config.loader import parse_yaml

    repo = Path(__file__).resolve().parents[2]
    files = sorted([*repo.glob("configs/*.yaml"), *repo.glob("missions/*.yaml")])
    assert len(files) >= 10
    for path in files:
        text = path.read_text(encoding="utf-8")
        assert repr(parse_yaml(text)) == repr(yaml.safe_load(text)), path
    with pytest.raises(yaml.MarkedYAMLError, match=r"found character '\\t'"):
        parse_yaml("a: 1\n\tb: 2\n")


def test_cli_exits_2_with_one_line(mutated_config, capsys) -> None:
    path = mutated_config("x650.yaml", lambda d: d["channels"]["y"].update(f=0.0))
    assert main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "channels.y.f" in err and "Traceback" not in err


@pytest.mark.realtime
def test_cli_subprocess_has_no_traceback(mutated_config) -> None:
    path = mutated_config("x650.yaml", lambda d: d["channels"]["x"].update(K=[1.0]))
    proc = subprocess.run(
        [sys.executable, "-m", "mavdq", "analyze", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "channels.x.K" in proc.stderr


def test_extends_overrides_only_what_it_names(repo_root: Path, paper) -> None:
    variant = load_controller_config(repo_root / "configs/paper-table1-kz-redesigned.yaml")
    assert variant.channels.z.K != paper.channels.z.K
    assert variant.channels.x == paper.channels.x and variant.limits == paper.limits
    assert variant.name != paper.name


def test_a_copied_variant_and_a_users_extends_find_the_shipped_config(
    repo_root: Path, tmp_path: Path
) -> None:
    """``extends:`` beside the file first, then the shipped config of that name, as a
    mission's ``config:`` resolves: a copy of a shipped variant works in any folder."""
    shipped = repo_root / "configs/paper-table1-kz-redesigned.yaml"
    copy = tmp_path / shipped.name
    copy.write_text(shipped.read_text())
    assert load_controller_config(copy) == load_controller_config(shipped)
    mine = tmp_path / "my-quad.yaml"
    mine.write_text("extends: x650\nname: my-quad\n")
    assert (
        load_controller_config(mine).channels
        == load_controller_config(repo_root / "configs/x650.yaml").channels
    )
    beside = tmp_path / "x650.yaml"  # a file of that name beside it wins over the shipped
    beside.write_text("extends: x650.yaml\n")
    mine.write_text("extends: x650.yaml\n")
    with pytest.raises(ConfigError, match="a loop of extends"):
        load_controller_config(mine)


def test_extends_loop_and_errors_name_the_file(tmp_path: Path) -> None:
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("extends: b.yaml\n")
    b.write_text("extends: a.yaml\n")
    with pytest.raises(ConfigError, match="a loop of extends"):
        load_controller_config(a)
    c = tmp_path / "c.yaml"
    c.write_text(f"extends: {repo_root_config()}\nchannels:\n  x:\n    f: 0.0\n")
    with pytest.raises(ConfigError, match=r"c\.yaml: channels\.x\.f: expected a number > 0"):
        load_controller_config(c)


def test_an_extends_that_names_no_file_is_said_by_the_file_that_names_it(
    tmp_path: Path,
) -> None:
    """In a chain of extends, the error names the file whose ``extends:`` is wrong."""
    mine = tmp_path / "mine.yaml"
    mine.write_text("extends: sub/missing.yaml\nname: mine\n")
    two = tmp_path / "two.yaml"
    two.write_text("extends: mine.yaml\nname: two\n")
    missing = (tmp_path / "sub" / "missing.yaml").resolve()
    with pytest.raises(ConfigError) as raised:
        load_controller_config(two)
    assert str(raised.value) == (
        f"{mine}: extends: {missing}: no such file (a path is taken relative to {tmp_path})"
    )
    (tmp_path / "sub").mkdir()
    mine.write_text(f"extends: {tmp_path / 'sub'}\nname: mine\n")  # a folder
    with pytest.raises(ConfigError, match=r"mine\.yaml: extends: \S*sub is a folder; expected"):
        load_controller_config(two)
    mine.write_text("extends: sub\nname: mine\n")  # a bare name: a folder, no shipped config
    with pytest.raises(ConfigError, match=r"mine\.yaml: extends: \S*sub: is a folder, nor a "):
        load_controller_config(two)
    (tmp_path / "x650").mkdir()  # a folder does not hide the shipped config of its name
    mine.write_text("extends: x650\nname: mine\n")
    assert load_controller_config(two).name == "two"
    for empty in ("''", "' '"):
        mine.write_text(f"extends: {empty}\nname: mine\n")
        with pytest.raises(ConfigError, match=r"mine\.yaml: extends: expected a config file name"):
            load_controller_config(two)
    mine.write_text("extends: nothere\nname: mine\n")  # a bare name: no shipped config
    with pytest.raises(
        ConfigError,
        match=r"mine\.yaml: extends: \S*nothere: no such file, "
        "nor a shipped config of that name",
    ):
        load_controller_config(two)


def repo_root_config() -> str:
    return str(Path(__file__).resolve().parents[2] / "configs" / "x650.yaml")
