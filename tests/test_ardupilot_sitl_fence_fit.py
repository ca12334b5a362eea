"""Fences that fit, against a real ArduPilot Rover SITL (opt-in; see test_ardupilot_sitl.py for
how to run it, and run it alone: SITL binds fixed ports).

- its fence storage, as :mod:`rover_nfs.mission.fence_capacity` predicts: 85 items get
  NO_SPACE ("Only 84 items are supported"); the largest fence that fits (671 bytes by
  ArduPilot's count, 672 with the end marker) is stored; one of 673 is refused with "Fence
  exceeds storage size" (and the link says so). A fence of exactly 672 by ArduPilot's count
  passes its check, writes its end marker past the storage, and leaves SITL answering nothing
  (seen): not tried here;
- with ``BRD_SD_FENCE 1`` (1 kB on the SD card, read at boot) 84 items are stored;
- a map whose fence needs simplifying is fitted to what the vehicle says it holds, uploaded
  and read back as sent.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest
from shapely.geometry import Polygon
from test_ardupilot_sitl import _config as sitl_config
from test_ardupilot_sitl import pytestmark as sitl_pytestmark

from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.link import connect
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.mission import (
    Fence,
    FenceCapacity,
    FenceCircle,
    FencePolygon,
    MissionType,
    first_difference,
    fit_map_fence,
)
from rover_nfs.mission.fence_capacity import (
    SD_FENCE_PARAM,
    ardupilot_space_required,
    fence_item_count,
)
from rover_nfs.protocol import MissionResult, VehicleRejectedError
from rover_nfs.run.params import read_params_if_present
from sitl.ardupilot import ArduPilotConfig, ArduPilotSitl

# Opt-in, as test_ardupilot_sitl's tests are (ARDUPILOT_SITL_BIN).
pytestmark = sitl_pytestmark

HOME = (-35.3632621, 149.1652374)


def _config(tmp_path: Path, *extra_params: str) -> ArduPilotConfig:
    """test_ardupilot_sitl's SITL, with ``extra_params`` lines in a parameter file of its own."""
    config = sitl_config(tmp_path)
    if not extra_params:
        return config
    extra = tmp_path / "extra.parm"
    extra.write_text("".join(f"{line}\n" for line in extra_params))
    return replace(config, defaults=(*config.defaults, extra))


def _polygon(k: int, n: int) -> FencePolygon:
    lat0 = HOME[0] + 1e-3 * (k + 1)
    return FencePolygon(tuple((round(lat0 + 1e-4 * math.sin(2 * math.pi * i / n), 7),
                               round(HOME[1] + 1e-4 * math.cos(2 * math.pi * i / n), 7))
                              for i in range(n)), inclusion=False)


def _fence(sizes: list[int], circles: int = 0) -> Fence:
    return Fence(tuple(_polygon(k, n) for k, n in enumerate(sizes)),
                 tuple(FenceCircle((HOME[0] - 1e-3 * (k + 1), HOME[1]), 5.0, inclusion=False)
                       for k in range(circles)))


def _orchard() -> Map:
    """A 24-vertex round boundary and ten trees drawn as 12-gons: 1179 bytes as drawn."""
    def ngon(cx: float, cy: float, r: float, n: int) -> list[tuple[float, float]]:
        return [(cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n))
                for k in range(n)]
    trees = [Obstacle(f"tree-{k}", Polygon(ngon(-36 + 8 * k, 10, 0.8, 12)))
             for k in range(10)]
    return Map.create(boundary=ngon(0, 0, 60, 24), obstacles=trees, start=(-40, -20),
                      goal=(40, -20), origin=GeoOrigin(*HOME, 584.0))


@pytest.mark.timeout(600)
def test_ardupilot_fence_storage_is_as_predicted(tmp_path: Path) -> None:
    default = FenceCapacity.ardupilot_default()
    too_many, largest, over = _fence([17] * 5), _fence([27] * 3, 1), _fence([21, 20, 20, 20], 1)
    assert fence_item_count(too_many) == 85 > default.items
    assert ardupilot_space_required(largest) == 671 and default.fits(largest)
    assert ardupilot_space_required(over) == 673 and not default.fits(over)
    with ArduPilotSitl(_config(tmp_path)) as sitl, connect(sitl.endpoint, timeout_s=60.0) as link:
        assert read_params_if_present(link, [SD_FENCE_PARAM]) == {SD_FENCE_PARAM: 0.0}
        with pytest.raises(VehicleRejectedError) as no_space:
            link.upload(too_many.to_mission(), transfer="mission")
        assert no_space.value.result is MissionResult.NO_SPACE
        assert "Only 84 items are supported" in str(no_space.value)

        assert link.upload(largest.to_mission(), transfer="mission").verified
        with pytest.raises(VehicleRejectedError) as refused:
            link.upload(over.to_mission(), transfer="mission")
        assert "Fence exceeds storage size" in str(refused.value)
        # Refused whole: the fence before stays.
        kept = link.download(MissionType.FENCE)
        assert first_difference(largest.to_mission(), kept) is None

        # A map's fence, simplified to fit what the vehicle holds, then read back.
        orchard = _orchard()
        capacity = FenceCapacity.from_params(read_params_if_present(link, [SD_FENCE_PARAM]))
        assert capacity == default
        fitted = fit_map_fence(orchard, clearance_m=2.0, frame=LocalFrame(orchard.origin),
                               capacity=capacity)
        assert fitted.changes and fitted.drawn_bytes == 1179 and capacity.fits(fitted.fence)
        report = link.upload(fitted.fence.to_mission())
        assert report.verified
        back = link.download(MissionType.FENCE)
        assert first_difference(fitted.fence.to_mission(), back) is None


@pytest.mark.timeout(600)
def test_brd_sd_fence_gives_ardupilot_room_for_84_items(tmp_path: Path) -> None:
    fence = _fence([21] * 4)
    capacity = FenceCapacity.from_params({SD_FENCE_PARAM: 1.0})
    assert fence_item_count(fence) == 84 and capacity.fits(fence)
    with ArduPilotSitl(_config(tmp_path, f"{SD_FENCE_PARAM} 1")) as sitl, connect(
            sitl.endpoint, timeout_s=60.0) as link:
        params = read_params_if_present(link, [SD_FENCE_PARAM])
        assert FenceCapacity.from_params(params) == capacity
        assert link.upload(fence.to_mission(), transfer="mission").verified
        assert first_difference(fence.to_mission(), link.download(MissionType.FENCE)) is None
        with pytest.raises(VehicleRejectedError, match="Only 128 items are supported"):
            link.upload(_fence([43, 43, 43]).to_mission(), transfer="mission")
