"""Test-suite settings shared by every module."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

# Property tests draw the same examples on every run (CI must not flake on a new random
# draw) and keep no example database in the clone.
settings.register_profile("rover-nfs", derandomize=True, database=None, deadline=None)
settings.load_profile("rover-nfs")

# Helper modules beside the tests (planning_checks, run_fixtures, sitl_fixtures) import by name.
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture
def no_system_clock(monkeypatch: pytest.MonkeyPatch) -> None:
    """The system's clocks fail the test if anything reads them: the link must read its own
    (in-memory tests hand it a test clock)."""
    def read(*_args: Any) -> float:
        raise AssertionError("the system clock was read")

    monkeypatch.setattr(time, "monotonic", read)
    monkeypatch.setattr(time, "perf_counter", read)


@pytest.hookimpl(optionalhook=True)  # xdist's hook: unknown when it is not loaded (-p no:xdist)
def pytest_xdist_make_scheduler(config: pytest.Config, log: Any) -> Any:
    """With ``-n``, a worker that runs out of tests takes some of the other's (xdist's
    ``worksteal``) rather than idling while the other ends its share: a few tests here take
    seconds where most take milliseconds, and ``load`` hands them out once, in collection
    order. Another ``--dist`` asked for is left as it is."""
    if config.getoption("dist") != "load":
        return None
    from xdist.scheduler import WorkStealingScheduling

    return WorkStealingScheduling(config, log)


#: Modules whose tests take seconds each, most of it waiting on a simulated rover in wall time
#: or a serial line's baud rate: run first, so that no worker is left with one of them at the
#: end while the others have nothing to do (the measured durations of a suite run).
SLOW_MODULES = ("test_serial_run", "test_run_e2e", "test_run_ends", "test_examples",
                "test_upload_benchmark_smoke", "test_run_field_trust", "test_link_forward",
                "test_run_through", "test_serial_link", "test_run_safety_e2e",
                "test_cli_options_demo", "test_run_goals_cli", "test_run_sequencer",
                "test_sitl_socket", "test_cli_transfer", "test_run_record", "test_vehicle_map",
                "test_serial_sitl", "test_run_arming_wait", "test_fence_fit_rover",
                "test_link_transfer")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The tests of :data:`SLOW_MODULES` first, each module's in its own order."""
    def rank(item: pytest.Item) -> int:
        name = item.module.__name__ if item.module is not None else ""
        return SLOW_MODULES.index(name) if name in SLOW_MODULES else len(SLOW_MODULES)

    items.sort(key=rank)  # stable: the rest keep their order
