"""The field run script in examples/ works as shipped, against the simulated rover."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from run_fixtures import rover_on_start

from rover_nfs.examples import load_example
from rover_nfs.maps.io import save_map

SCRIPT = Path(__file__).resolve().parent.parent / "examples" / "field_run.py"


def test_field_run_script_drives_the_simulated_rover(tmp_path: Path) -> None:
    map_ = load_example("paper")
    save_map(map_, tmp_path / "paddock.json")
    # The simulated rover turns for the next waypoint once within WP_RADIUS, which cuts a
    # corner more than ArduPilot's blend (the model the corners are placed for) at 1 m; at
    # 0.5 m its cut is within the model's.
    with rover_on_start(map_, speedup=100.0, wp_radius_m=0.5) as rover:  # soon over
        result = subprocess.run(
            [sys.executable, str(SCRIPT), "--connect", rover.endpoints[0], "--map",
             str(tmp_path / "paddock.json")],
            capture_output=True, text=True, timeout=120, cwd=tmp_path,
        )
        fence_items = len(rover.state.fence_items)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "complete: goal reached" in result.stdout
    assert fence_items > 0  # FENCE = True in the script
    assert list(tmp_path.glob("run-*/route.png"))
