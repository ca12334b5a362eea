"""The transfer soak, short: 24 verified uploads through 0-50 % loss with duplication and
reordering, two of them with a reboot mid-transfer, by the mission protocol and by MAVFTP.
No upload may report success while the rover's stored mission differs, and every failure must
be a RoverNfsError with a message.

The 24 uploads run against the simulated rover in memory, on a test clock, through sitl's own
fault model, judged by the soak's own check (``transfer_soak._one_upload``): the same
missions, losses and reboots as the soak's rover over a socket, at real-time timings (the
link's and the rover's timers unscaled), and the same on every run. A short run of the soak
itself over a socket shows the benchmark runs. The full run is
``python benchmarks/transfer_soak.py`` (500 uploads)."""

from __future__ import annotations

import dataclasses
import random
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from memory_vehicle import (
    LossyMemoryConnection,
    MemoryConnection,
    TestClock,
    ground_link,
    memory_vehicle,
)

from rover_nfs.link import VehicleLink
from rover_nfs.mission import Mission
from sitl import FaultConfig
from sitl.mission_items import MISSION
from sitl.vehicle import Vehicle

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import transfer_soak  # type: ignore[import-not-found]  # noqa: E402


class MemoryRover:
    """What the soak's check asks of a rover (``state.reboots``, ``state.mission_items``,
    ``schedule_reboot``), of a vehicle in memory."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle

    @property
    def state(self) -> SimpleNamespace:
        return SimpleNamespace(reboots=self.vehicle.reboots,
                               mission_items=self.vehicle.missions.items(MISSION))

    def schedule_reboot(self, after_items: int | None) -> None:
        self.vehicle.reboot_after_items = after_items


def memory_level(loss: float, uploads: int, seed: int, sizes: tuple[int, int],
                 transfer: str) -> transfer_soak.Level:
    """``transfer_soak.run_level`` (one rover) against the rover in memory: its missions,
    reboots, faults and rover, at real time."""
    level = transfer_soak.Level(loss)
    rng = random.Random(f"soak:{seed}:{loss}:0")
    faults = FaultConfig(loss=loss, dup=transfer_soak.DUP, reorder=transfer_soak.REORDER,
                         seed=seed * 1000, reorder_delay_ms=transfer_soak.REORDER_DELAY_MS)
    vehicle = memory_vehicle(ekf_delay_s=3.0, storage_ready_s=1.5)
    connection = LossyMemoryConnection(vehicle, TestClock(), up=faults)
    rover = MemoryRover(vehicle)
    link: VehicleLink | None = None
    for index in range(uploads):
        if link is None:
            link = ground_link(connection, timeout_s=10.0)
        n_items = rng.randint(*sizes)
        mission = transfer_soak.build_mission(rng, n_items)
        reboot_every = transfer_soak.REBOOT_EVERY
        reboot_at = (rng.randint(0, n_items - 1) if index % reboot_every == reboot_every // 2
                     else None)
        link = transfer_soak._one_upload(level, rover, link, mission, index, reboot_at,
                                         f"seed {seed}, in memory", transfer)
    level.seconds = connection.clock.now_s
    return level


@pytest.mark.parametrize("transfer", ["mission", "ftp"])
def test_short_soak_has_no_wrong_success_and_only_clear_errors(transfer: str) -> None:
    levels = [memory_level(loss, 6, 3, (5, 30), transfer) for loss in (0.0, 0.1, 0.3, 0.5)]
    assert sum(lv.uploads for lv in levels) == 24
    assert sum(lv.reboots for lv in levels) >= 2, "the reboots must have happened"
    for lv in levels:
        assert lv.wrong == 0 and lv.unclear == 0, "\n".join(lv.cases)
        assert lv.verified + lv.failed == lv.uploads
        assert all(kind.split(": ", 1)[1] for kind in lv.kinds)  # every message is non-empty
    perfect = levels[0]
    # Without loss only the rebooted uploads may fail.
    assert perfect.failed == perfect.reboots_failed


def test_the_soak_runs_over_a_socket() -> None:
    # Two uploads to a rover on a socket through 0 and 30 % loss: the benchmark's own loop.
    levels = transfer_soak.run_all([0.0, 0.3], per_level=1, seed=3, speedup=100.0,
                                   sizes=(5, 10), rovers=1, jobs=1, transfer="mission")
    assert [lv.uploads for lv in levels] == [1, 1]
    assert all(lv.wrong == 0 and lv.unclear == 0 for lv in levels)
    assert levels[0].verified == 1
    rows = transfer_soak.report(levels).splitlines()[1:3]
    assert [row.split()[:2] for row in rows] == [["0%", "1"], ["30%", "1"]]


def test_the_stored_mission_check_tells_a_different_mission() -> None:
    """The soak's own check is not vacuous: it passes the mission uploaded and catches a
    mission differing in one position, one altitude or one item count."""
    rng = random.Random(5)
    mission = transfer_soak.build_mission(rng, 12)
    vehicle = memory_vehicle(ekf_delay_s=0.1, boot_s=0.1)
    with ground_link(MemoryConnection(vehicle, TestClock())) as link:
        link.upload(mission, verify=True)
    stored = vehicle.missions.items(MISSION)
    assert transfer_soak.stored_difference(mission, stored) is None
    items = list(mission.items)
    moved = Mission((*items[:5], items[6], *items[6:]), home_seq0=True)
    assert transfer_soak.stored_difference(moved, stored) is not None
    shorter = Mission(tuple(items[:-1]), home_seq0=True)
    assert transfer_soak.stored_difference(shorter, stored) == "stored 12 items, sent 11"
    higher = [dataclasses.replace(item, alt_m=item.alt_m + 0.02) for item in items]
    assert transfer_soak.stored_difference(Mission(tuple(higher), home_seq0=True),
                                           stored) is not None
