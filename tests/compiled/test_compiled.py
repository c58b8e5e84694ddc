"""Which form of each compiled module runs (:mod:`mavdq.compiled`): the mypyc build when it
is the current source's, the source otherwise, and never a stale build; the same rule and
the same fallback for the plant's stepping kernel, the rate tick, the geofence check and the
estimate guard."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mavdq.compiled import choose

REPO = Path(__file__).resolve().parents[2]


def _files(tmp_path: Path, record: str | None) -> tuple[Path, Path]:
    """A source, a "compiled module" beside it, and its build record (None: no record)."""
    source = tmp_path / "kernel.py"
    built = tmp_path / "kernel.cpython-311-x86_64-linux-gnu.so"
    source.write_text("# source\n")
    built.write_bytes(b"\x7fELF")
    if record is not None:
        (tmp_path / "kernel.sha256").write_text(record + "\n")
    return built, source


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def test_a_compiled_module_built_from_its_source_runs(tmp_path: Path) -> None:
    built, source = _files(tmp_path, record=_digest("# source\n"))
    assert choose(built, source, forced_interpreted=False) == "compiled"


def test_a_compiled_module_of_another_source_is_not_run(tmp_path: Path) -> None:
    built, source = _files(tmp_path, record=_digest("# the source before an edit\n"))
    assert choose(built, source, forced_interpreted=False) == "stale"
    bare = tmp_path / "no-record"
    bare.mkdir()
    built, source = _files(bare, record=None)  # no record: nothing vouches for it
    assert choose(built, source, forced_interpreted=False) == "stale"


def test_the_environment_can_force_the_source(tmp_path: Path) -> None:
    built, source = _files(tmp_path, record=_digest("# source\n"))
    assert choose(built, source, forced_interpreted=True) == "forced"
    assert choose(source, source, forced_interpreted=False) == "interpreted"  # nothing built


# Each compiled module: where its choice is read, the name its warnings give it, and a use
# of it after the import that must work whichever form runs (printing True).
KERNELS = {
    "mavdq.sim.physics.kernel": (
        "from mavdq.sim.physics import kernel_select as chosen\nKIND = chosen.KERNEL_KIND",
        "physics kernel",
        """
from mavdq.sim.physics import Plant, load_mock_config
plant = Plant(load_mock_config(CONFIGS / "mock-x650.yaml", "calm"), seed=1)
plant.reset((0.0, 0.0, -10.0), airborne=True)
plant.set_armed(True)
plant.set_rate_setpoint((0.0, 0.0, 0.0), 1.0)
plant.step(0.5)
print(plant.true_state().position_ned[2] < -10.5)  # full thrust: it climbed
""",
    ),
    "mavdq.control.rate_kernel": (
        "from mavdq.control import rate_kernel_select as chosen\nKIND = chosen.KERNEL_KIND",
        "rate tick",
        """
from mavdq.config import load_controller_config
from mavdq.control.decoupled import DecoupledController
from mavdq.control.types import Reference, VehicleState
controller = DecoupledController(load_controller_config(CONFIGS / "x650.yaml"))
hover = VehicleState((0.0, 0.0, -5.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)
print(controller._tick is not None)
print(controller.update(hover, Reference(position=(1.0, 0.0, -5.0))).thrust > 0.0)
""",
    ),
    "mavdq.service.fence_kernel": (
        "from mavdq.service import geofence as chosen\nKIND = chosen.QUICK_KERNEL_KIND",
        "geofence check",
        """
from mavdq.config import load_controller_config
from mavdq.service.geofence import Fence, fence_brake
config = load_controller_config(CONFIGS / "x650.yaml")
check = Fence(config.geofence, (0.0, 0.0, 0.0)).quick_check(fence_brake(config))
print(check.passes((0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0)))
""",
    ),
    "mavdq.service.estimate_kernel": (
        "from mavdq.service import estimate as chosen\nKIND = chosen.KERNEL_KIND",
        "estimate guard",
        """
from mavdq.config import load_controller_config
from mavdq.service.estimate import EstimateConditioner
guard = EstimateConditioner(load_controller_config(CONFIGS / "x650.yaml").estimate)
print(guard.condition(1000, (1.0, 2.0, -3.0, 0.1, 0.0, 0.0)) == (1.0, 2.0, -3.0, 0.1, 0.0, 0.0))
""",
    ),
}


@pytest.mark.skipif(
    not os.environ.get("MAVDQ_EXPECT_COMPILED_KERNEL"),
    reason="only where the build is known to compile (.ci/run sets MAVDQ_EXPECT_COMPILED_KERNEL)",
)
@pytest.mark.parametrize("module", list(KERNELS))
def test_the_build_compiled_it(module: str) -> None:
    namespace: dict[str, object] = {}
    exec(KERNELS[module][0], namespace)
    assert namespace["KIND"] == "compiled (mypyc)", namespace["KIND"]


BROKEN_BUILD = """
import sys
import warnings
from importlib.abc import MetaPathFinder
from pathlib import Path

MODULE, CONFIGS = sys.argv[1], Path(sys.argv[2])


class Broken(MetaPathFinder):  # a compiled module whose shared library does not load
    def find_spec(self, name, path=None, target=None):
        if name == MODULE:
            raise ImportError("__mypyc: cannot open shared object file")
        return None


sys.meta_path.insert(0, Broken())
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
{choice}
print(KIND)
print(any("does not load" in str(w.message) for w in caught))
{use}
"""


@pytest.mark.realtime
@pytest.mark.parametrize("module", list(KERNELS))
def test_a_compiled_module_that_does_not_load_runs_from_its_source(module: str) -> None:
    choice, what, use = KERNELS[module]
    script = BROKEN_BUILD.format(
        choice="\n".join(f"    {line}" for line in choice.splitlines()), use=use
    )
    proc = subprocess.run(
        [sys.executable, "-c", script, module, str(REPO / "configs")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[:2] == [f"interpreted (the compiled {what} does not load)", "True"], lines
    assert lines[2:] and all(line == "True" for line in lines[2:]), lines
