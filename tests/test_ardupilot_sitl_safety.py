"""The vehicle's own safety state on a real ArduPilot Rover SITL (opt-in, as
``test_ardupilot_sitl.py``: set ``ARDUPILOT_SITL_BIN``): read as ArduPilot reports it, and an
old enabled fence the route would leave refused before arming."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from rover_nfs.errors import UnsafeRunError
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import connect
from rover_nfs.mission.fence import Fence, FencePolygon
from rover_nfs.run import FieldRun, RunConfig
from rover_nfs.run.params import set_param
from sitl.ardupilot import ARDUPILOT_BIN_ENV, ArduPilotConfig, ArduPilotSitl

BINARY = os.environ.get(ARDUPILOT_BIN_ENV)

pytestmark = [
    pytest.mark.ardupilot,
    pytest.mark.skipif(not BINARY, reason=f"set {ARDUPILOT_BIN_ENV} to an ArduPilot Rover SITL "
                                          "binary (ardurover) to run against real ArduPilot"),
]


@pytest.mark.timeout(600)
def test_an_old_enabled_fence_is_read_and_refused_on_ardupilot(tmp_path: Path) -> None:
    map_ = load_example("paper")
    assert map_.origin is not None and map_.start is not None and BINARY
    frame = LocalFrame(map_.origin)
    lat, lon = frame.to_latlon(*map_.start)
    defaults = tuple(Path(p) for p in os.environ.get("ARDUPILOT_SITL_DEFAULTS", "").split(",")
                     if p)
    config = ArduPilotConfig(binary=Path(BINARY), home=(float(lat), float(lon),
                                                        map_.origin.alt_m, 0.0),
                             port=0, speedup=5.0, defaults=defaults, workdir=tmp_path)
    corners = [frame.to_latlon(x, y) for x, y in ((-10, -30), (50, -30), (50, 30), (-10, 30))]
    old = Fence((FencePolygon(tuple((float(a), float(b)) for a, b in corners), inclusion=True),))
    with ArduPilotSitl(config) as sitl:
        link = connect(sitl.endpoint, timeout_s=60.0)
        link.upload(old.to_mission())
        set_param(link, "FENCE_ENABLE", 1.0)
        with FieldRun(link, map_, clearance_m=1.0,
                      run_config=RunConfig(ready_timeout_s=180.0)) as run:
            run.plan()
            assert run.safety is not None
            # Rover has the radio failsafe; ArduPilot reports home once it has a position.
            assert run.safety.value("FS_THR_ENABLE") is not None
            assert run.safety.home is not None and len(run.safety.fence.polygons) == 1
            with pytest.raises(UnsafeRunError, match="outside inclusion polygon 1"):
                run.upload()
            assert not run.uploads  # refused before anything was uploaded or armed
