"""The vehicle's own safety state, read before anything moves, against the simulated rover: in
memory on a test clock (reading it, putting parameters back), and over a real TCP socket on
127.0.0.1 port 0 with ``rover-nfs run`` and ``upload`` (an old enabled fence, an RTL line through
an obstacle, a vehicle standing in an exclusion zone of the fence being uploaded)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from memory_vehicle import MemoryConnection, TestClock, ground_link, memory_vehicle
from run_fixtures import rover_on_start
from shapely.geometry import box

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import InputError, LinkError
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import VehicleLink, connect
from rover_nfs.maps.io import save_map
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.mission.fence import Fence, FencePolygon, Rally, RallyPoint
from rover_nfs.run import FieldRun
from rover_nfs.run.params import ParamChanges, RestoreReport, read_params_if_present
from rover_nfs.run.vehicle_safety import read_vehicle_safety

HOME = (-35.363262, 149.165237, 584.0)


def memory_link(**vehicle: object) -> tuple[VehicleLink, object]:
    clock = TestClock()
    sim = memory_vehicle(**vehicle)  # type: ignore[arg-type]
    return ground_link(MemoryConnection(sim, clock)), sim


def test_the_safety_state_is_read_with_its_fence_rally_points_and_home() -> None:
    # Home comes with the EKF's position: soon after boot here, so the read reports it.
    link, _sim = memory_link(params={"FENCE_ENABLE": 1, "FS_GCS_ENABLE": 1}, ekf_delay_s=0.5)
    lat, lon = HOME[0] + 1e-4, HOME[1]
    fence = Fence((FencePolygon(((lat, lon), (lat, lon + 1e-4), (lat + 1e-4, lon)),
                                inclusion=True),))
    link.upload(fence.to_mission())
    link.upload(Rally((RallyPoint(lat, lon),)).to_mission())
    state = read_vehicle_safety(link)
    assert state.value("FENCE_ENABLE") == 1 and state.value("FENCE_ACTION") == 1
    assert state.value("FS_GCS_ENABLE") == 1 and state.value("FS_ACTION") == 2
    assert state.value("FS_THR_ENABLE") == 1  # Rover's default (no RC here: it never acts)
    got = [c for vertex in state.fence.polygons[0].vertices for c in vertex]
    assert got == pytest.approx([c for vertex in fence.polygons[0].vertices for c in vertex])
    assert [(p.lat_deg, p.lon_deg) for p in state.rally.points] == [pytest.approx((lat, lon))]
    assert state.home == pytest.approx(HOME[:2], abs=1e-7)
    assert state.describe()[0].startswith("vehicle fence: enabled (FENCE_TYPE 6: circle 300 m, "
                                          "polygons; 1 zone), FENCE_ACTION 1 (RTL or Hold)")


def test_param_changes_go_back_last_set_first_to_their_first_value() -> None:
    link, sim = memory_link()
    changes = ParamChanges(link)
    changes.set("WP_RADIUS", 3.0)
    changes.set("FENCE_ACTION", 2.0)
    changes.set("WP_RADIUS", 4.0)  # set twice: back to the value before the first
    changes.set("FS_ACTION", 2.0)  # already 2: nothing to put back
    assert [name for name, _old, _new in changes.changes] == ["WP_RADIUS", "FENCE_ACTION"]
    assert sim.params["WP_RADIUS"] == 4.0  # type: ignore[attr-defined]
    report = changes.restore()
    assert report.restored == [("FENCE_ACTION", 1.0), ("WP_RADIUS", 2.0)]
    assert sim.params["WP_RADIUS"] == 2.0 and sim.params["FENCE_ACTION"] == 1.0  # type: ignore[attr-defined]
    assert report.lines() == ["parameters put back: FENCE_ACTION 1, WP_RADIUS 2"]


def test_parameters_stay_as_set_while_the_rover_may_be_moving() -> None:
    link, sim = memory_link()
    map_ = load_example("paper")
    run = FieldRun(link, map_)
    run.param_changes.set("WP_RADIUS", 3.0)
    run.rover_known_stopped = False  # e.g. the link was lost mid-drive
    report = run.restore_params()
    assert report.kept == [("WP_RADIUS", 2.0)] and not report.restored
    assert "the rover may still be moving" in report.lines()[0]
    assert sim.params["WP_RADIUS"] == 3.0  # type: ignore[attr-defined]


def test_a_parameter_the_vehicle_lacks_costs_a_quiet_time_not_the_timeout() -> None:
    link, _sim = memory_link()
    started_s = link.clock()
    # FS_EKF_ACTION is Rover's, not the simulated rover's.
    values = read_params_if_present(link, ["WP_RADIUS", "FS_EKF_ACTION"], timeout_s=5.0)
    assert values == {"WP_RADIUS": 2.0, "FS_EKF_ACTION": None}
    assert link.clock() - started_s < 0.5  # on the test clock: 0.3 s after the last answer


def test_a_vehicle_that_answers_no_parameter_is_a_link_error() -> None:
    link, _sim = memory_link()
    with pytest.raises(LinkError, match="did not answer for parameter"):
        read_params_if_present(link, ["NOT_A_PARAM"], timeout_s=2.0)


def test_the_restore_report_says_what_went_back_what_could_not_and_what_was_kept() -> None:
    report = RestoreReport(restored=[("WP_RADIUS", 2.0)],
                           failed=[("FENCE_ACTION", 1.0, "the vehicle did not answer")])
    assert report.lines() == ["parameters put back: WP_RADIUS 2",
                              "could not put FENCE_ACTION back to 1: the vehicle did not answer"]
    kept = RestoreReport(kept=[("FS_ACTION", 1.0)], reason="--keep-params")
    assert kept.lines() == ["parameters left as the run set them (FS_ACTION was 1): "
                            "--keep-params"]


def test_an_unknown_action_choice_is_bad_input() -> None:
    link, _sim = memory_link()
    with pytest.raises(InputError, match="fence_action: expected one of keep, hold"):
        FieldRun(link, load_example("paper"), fence_action="rtl")


# -- over TCP, with the command line ------------------------------------------------------------

def _put_old_fence(url: str, map_: Map) -> None:
    """What an earlier ``run --fence`` on a smaller field leaves: its fence, enabled."""
    assert map_.origin is not None
    frame = LocalFrame(map_.origin)
    corners = [(-10.0, -30.0), (50.0, -30.0), (50.0, 30.0), (-10.0, 30.0)]
    vertices = []
    for x, y in corners:
        lat, lon = frame.to_latlon(x, y)
        vertices.append((float(lat), float(lon)))
    with connect(url) as link:
        link.upload(Fence((FencePolygon(tuple(vertices), inclusion=True),)).to_mission())


def _never_moved(rover) -> bool:
    state = rover.state
    xs = [x for _t, x, _y in state.track] or [state.x_east_m]
    ys = [y for _t, _x, y in state.track] or [state.y_north_m]
    return not state.armed and max(xs) - min(xs) < 0.1 and max(ys) - min(ys) < 0.1


def test_an_old_enabled_fence_the_route_would_leave_is_refused_before_arming(
        tmp_path: Path, capsys) -> None:
    map_ = load_example("paper")
    with rover_on_start(map_) as rover:
        _put_old_fence(rover.endpoints[0], map_)
        rover.set_param("FENCE_ENABLE", 1)
        rover.set_param("FENCE_ACTION", 2)
        code = main(["run", "example:paper", "--connect", rover.endpoints[0], "--record",
                     str(tmp_path / "rec"), "--quiet"])
        assert _never_moved(rover)
        assert rover.state.mission_items == ()  # refused before anything was uploaded
    out, err = capsys.readouterr()
    assert code == ExitCode.UNSAFE_VEHICLE_SETTINGS == 12, err
    assert "vehicle fence: enabled (FENCE_TYPE 6: circle 300 m, polygons; 1 zone)" in out
    assert "the route would breach the fence the vehicle holds" in err
    assert "outside inclusion polygon 1 (around (20.0, 0.0) m" in err and " at (50.0, " in err
    assert "--fence replaces it" in err and "rover-nfs clear --fence" in err
    assert "Traceback" not in err


def test_with_fence_and_fence_action_hold_the_maps_fence_replaces_it_and_params_go_back() -> None:
    # FieldRun, as `run --fence --fence-action hold` (whose record's picture alone takes
    # seconds to draw).
    map_ = load_example("paper")
    with rover_on_start(map_, speedup=50.0, ekf_delay_s=1.0) as rover:
        _put_old_fence(rover.endpoints[0], map_)
        rover.set_param("FENCE_ENABLE", 1)
        with FieldRun(connect(rover.endpoints[0]), map_, fence=True,
                      fence_action="hold") as run:
            run.plan()
            run.upload()
            during = dict(rover.state.params)
            result = run.start()
        state = rover.state
    assert result.outcome == "complete", result
    assert state.mission_complete and not state.collisions
    assert len(state.fence_items) > 4  # the map's boundary and obstacles, not the old fence
    assert (during["FENCE_ACTION"], during["FENCE_ENABLE"]) == (2, 1)
    assert state.params["FENCE_ACTION"] == 1 and state.params["FENCE_ENABLE"] == 1
    assert "for this run: FENCE_ACTION 2 (Hold) for the run (--fence-action), put back " \
           "afterwards" in run.run_safety.describe()
    assert run.restore_report is not None
    assert run.restore_report.lines() == ["parameters put back: FENCE_ACTION 1"]


def test_an_rtl_line_through_an_obstacle_is_refused_and_wp_radius_goes_back(
        tmp_path: Path, capsys) -> None:
    # FENCE_ACTION 1 (the default): a breach would send the rover home in a straight line,
    # which from behind each obstacle goes through it. --wp-radius set WP_RADIUS for the run.
    map_ = load_example("paper")
    with rover_on_start(map_) as rover:
        code = main(["run", "example:paper", "--connect", rover.endpoints[0], "--fence",
                     "--wp-radius", "1.5", "--record", str(tmp_path / "rec"), "--quiet"])
        assert _never_moved(rover)
        params = rover.state.params
    out, err = capsys.readouterr()
    assert code == ExitCode.UNSAFE_VEHICLE_SETTINGS, out + err
    assert "a fence breach (FENCE_ACTION 1: RTL or Hold) would switch the rover to RTL" in err
    assert "goes through obstacle 'obstacle-1'" in err and "--fence-action hold" in err
    assert params["WP_RADIUS"] == 1.0 and params["FENCE_ENABLE"] == 0
    assert "parameters put back: WP_RADIUS 1" in out
    summary = json.loads((tmp_path / "rec" / "summary.json").read_text(encoding="utf-8"))
    assert summary["parameters_put_back"] == ["parameters put back: WP_RADIUS 1"]
    assert (summary["kind"], summary["exit_code"]) == ("unsafe vehicle settings", 12)


def test_keep_params_leaves_what_the_run_set_and_says_so(tmp_path: Path, capsys) -> None:
    map_ = load_example("paper")
    with rover_on_start(map_) as rover:
        code = main(["run", "example:paper", "--connect", rover.endpoints[0], "--fence",
                     "--wp-radius", "1.5", "--keep-params", "--record", str(tmp_path / "rec"),
                     "--quiet"])
        params = rover.state.params
    err = capsys.readouterr().err
    assert code == ExitCode.UNSAFE_VEHICLE_SETTINGS
    assert params["WP_RADIUS"] == 1.5
    assert "warning: parameters left as the run set them (WP_RADIUS was 1): --keep-params" in err


def test_a_stopped_run_puts_every_parameter_back(tmp_path: Path) -> None:
    map_ = load_example("paper")
    with rover_on_start(map_) as rover:
        with FieldRun(connect(rover.endpoints[0]), map_, fence=True,
                      fence_action="hold") as run:
            run.corner_allowance(wp_radius_m=1.5)
            run.plan()
            run.upload()
            during = dict(rover.state.params)
            result = run.start(stop_requested=lambda: rover.state.speed_m_s > 0.5)
        params = rover.state.params
    assert result.outcome == "stopped" and result.holding
    assert (during["WP_RADIUS"], during["FENCE_ACTION"], during["FENCE_ENABLE"]) == (1.5, 2, 1)
    assert (params["WP_RADIUS"], params["FENCE_ACTION"], params["FENCE_ENABLE"]) == (1.0, 1, 0)
    assert run.restore_report is not None
    assert [name for name, _ in run.restore_report.restored] == [
        "FENCE_ENABLE", "FENCE_ACTION", "WP_RADIUS"]


def test_upload_refuses_a_fence_with_the_vehicle_inside_one_of_its_exclusion_zones(
        tmp_path: Path, capsys) -> None:
    paper = load_example("paper")
    # The field with a post put where the rover stands: its fence would hold the rover in it.
    fenced = Map.create([*paper.obstacles, Obstacle("post", box(-2, -2, 2, 2))],
                        boundary=paper.boundary, origin=paper.origin, name="with a post")
    map_path = tmp_path / "post.json"
    save_map(fenced, map_path)
    mission = tmp_path / "m.waypoints"
    assert main(["mission", "example:paper", "-o", str(mission)]) == ExitCode.OK
    with rover_on_start(paper) as rover:
        url = rover.endpoints[0]
        code = main(["upload", str(mission), "--connect", url, "--fence-map", str(map_path),
                     "--quiet"])
        refused = rover.state
        forced = main(["upload", str(mission), "--connect", url, "--fence-map",
                       str(map_path), "--force", "--quiet"])
        uploaded = rover.state
    err = capsys.readouterr().err
    assert code == ExitCode.UNSAFE_VEHICLE_SETTINGS
    assert refused.fence_items == () and refused.mission_items == ()
    assert "stands inside exclusion polygon 3 'post'" in err
    assert "not uploaded" in err and "--force uploads it anyway" in err
    assert forced == ExitCode.OK and len(uploaded.fence_items) > 0
    assert "uploading anyway (--force)" in err


def test_a_speed_above_what_the_vehicle_drives_is_warned_of_when_planning() -> None:
    """The check of rover_nfs.run.speed wired into a run: CRUISE_SPEED 2 m/s at
    CRUISE_THROTTLE 50 % makes Rover's top speed 4 m/s; 6 m/s asked for is said to be more."""
    map_ = load_example("paper")
    assert map_.origin is not None and map_.start is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    home = (float(lat), float(lon), map_.origin.alt_m)
    fast = FieldRun(memory_link(home=home)[0], map_, speed_m_s=6.0)
    fast.plan()
    assert any("6 m/s is more than this vehicle can drive" in w for w in fast.warnings)
    assert fast.vehicle_params["CRUISE_THROTTLE"] == 50
    slow = FieldRun(memory_link(home=home)[0], map_, speed_m_s=3.0)
    slow.plan()
    assert not any("more than this vehicle can drive" in w for w in slow.warnings)
