"""The transfer soak, short: 24 verified uploads through 0-50 % loss with duplication and
reordering, two of them with a reboot mid-transfer, by the mission protocol and by MAVFTP.
No upload may report success while the rover's stored mission differs, and every failure must
be a RoverNfsError with a message.
The full run is ``python benchmarks/transfer_soak.py`` (500 uploads)."""

from __future__ import annotations

import dataclasses
import random
import sys
from pathlib import Path

import pytest

from rover_nfs.link import connect
from rover_nfs.mission import Mission
from sitl import SimulatedRover, SitlConfig

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import transfer_soak  # type: ignore[import-not-found]  # noqa: E402


@pytest.mark.parametrize("transfer", ["mission", "ftp"])
def test_short_soak_has_no_wrong_success_and_only_clear_errors(transfer: str) -> None:
    levels = transfer_soak.run_all([0.0, 0.1, 0.3, 0.5], per_level=6, seed=3, speedup=100.0,
                                   sizes=(5, 30), rovers=1, jobs=1, transfer=transfer)
    assert sum(lv.uploads for lv in levels) == 24
    assert sum(lv.reboots for lv in levels) >= 2, "the reboots must have happened"
    for lv in levels:
        assert lv.wrong == 0 and lv.unclear == 0, "\n".join(lv.cases)
        assert lv.verified + lv.failed == lv.uploads
        assert all(kind.split(": ", 1)[1] for kind in lv.kinds)  # every message is non-empty
    perfect = levels[0]
    # Without loss only the rebooted uploads may fail.
    assert perfect.failed == perfect.reboots_failed


def test_the_stored_mission_check_tells_a_different_mission() -> None:
    """The soak's own check is not vacuous: it passes the mission uploaded and catches a
    mission differing in one position, one altitude or one item count."""
    rng = random.Random(5)
    mission = transfer_soak.build_mission(rng, 12)
    config = SitlConfig(listen=("tcp:127.0.0.1:0",), speedup=20.0, boot_s=0.1,
                        ekf_delay_s=0.1)
    with SimulatedRover(config) as rover, connect(rover.endpoints[0], timeout_s=5.0) as link:
        link.upload(mission, verify=True)
        stored = rover.state.mission_items
    assert transfer_soak.stored_difference(mission, stored) is None
    items = list(mission.items)
    moved = Mission((*items[:5], items[6], *items[6:]), home_seq0=True)
    assert transfer_soak.stored_difference(moved, stored) is not None
    shorter = Mission(tuple(items[:-1]), home_seq0=True)
    assert transfer_soak.stored_difference(shorter, stored) == "stored 12 items, sent 11"
    higher = [dataclasses.replace(item, alt_m=item.alt_m + 0.02) for item in items]
    assert transfer_soak.stored_difference(Mission(tuple(higher), home_seq0=True),
                                           stored) is not None
