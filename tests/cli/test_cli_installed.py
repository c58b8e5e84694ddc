"""mavdq built as a wheel and installed in a fresh virtualenv works from an empty folder:
the shipped configs and missions travel inside the package.

The wheel is built from a copy of the checkout (nothing is written into it), without the
mypyc compile (MAVDQ_NO_COMPILE=1: the interpreted kernel gives the same results). The
fresh virtualenv gets mavdq from the wheel alone (``--no-deps``) and its dependencies
through a ``.pth`` line naming this environment's site-packages: a directory named that
way has its own ``.pth`` files ignored, so this environment's editable mavdq stays out.
"""

from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

import pytest

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
SOURCES = ("pyproject.toml", "setup.py", "README.md", "MANIFEST.in", "src", "configs", "missions")
NOT_SOURCES = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.so", "*.sha256")


def _run(*argv: str | Path, cwd: Path, env: dict[str, str] | None = None, timeout: float = 120):
    proc = subprocess.run(
        [str(a) for a in argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    assert proc.returncode == 0, f"{argv}: {proc.stdout}{proc.stderr}"
    return proc


def _build_wheel(tmp_path: Path) -> Path:
    tree = tmp_path / "tree"
    for name in SOURCES:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, tree / name, ignore=NOT_SOURCES)
        else:
            tree.mkdir(exist_ok=True)
            shutil.copy2(source, tree / name)
    # This environment builds it when its setuptools is new enough for pyproject.toml;
    # else pip makes the isolated build environment from its configured indexes.
    isolation = [] if int(version("setuptools").split(".")[0]) < 77 else ["--no-build-isolation"]
    env = {**os.environ, "MAVDQ_NO_COMPILE": "1"}
    dist = tmp_path / "dist"
    _run(sys.executable, "-m", "pip", "wheel", "--no-deps", *isolation, "-w", dist, tree,
         cwd=tmp_path, env=env, timeout=300)  # fmt: skip
    (wheel,) = dist.glob("mavdq-*.whl")
    return wheel


def _fresh_venv(tmp_path: Path, wheel: Path) -> Path:
    venv = tmp_path / "venv"
    _run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=tmp_path)
    python = venv / "bin" / "python"
    _run(sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index",
         wheel, cwd=tmp_path)  # fmt: skip
    purelib = _run(python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))",
                   cwd=tmp_path).stdout.strip()  # fmt: skip
    Path(purelib, "mavdq-test-dependencies.pth").write_text("\n".join(site.getsitepackages()))
    return venv


def test_an_installed_wheel_flies_a_shipped_mission_from_an_empty_folder(tmp_path: Path) -> None:
    venv = _fresh_venv(tmp_path, _build_wheel(tmp_path))
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("MAVDQ")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    mavdq = venv / "bin" / "mavdq"

    where = _run(venv / "bin" / "python", "-c", "import mavdq; print(mavdq.__file__)",
                 cwd=empty, env=env).stdout  # fmt: skip
    assert Path(where.strip()).is_relative_to(venv), where
    expected = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    assert _run(mavdq, "--version", cwd=empty, env=env).stdout == f"mavdq {expected}\n"
    flown = _run(mavdq, "fly", "hover", "--quiet", cwd=empty, env=env)
    assert "PASSED" in flown.stdout
    assert "--autopilot-config" in _run(mavdq, "sim", "--help", cwd=empty, env=env).stdout
    assert sorted(p.name for p in empty.iterdir()) == ["flights"]
