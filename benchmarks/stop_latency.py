"""How long from a signal to a rover that has stopped: ``rover-nfs run`` is sent SIGTERM (or
SIGINT, SIGHUP) while the simulated rover drives in AUTO, and three times are taken from the
moment the signal is sent:

- *HOLD entered*: the simulated rover's mode is HOLD (polled every millisecond in this process);
- *HOLD confirmed*: the run prints its verdict ("stopped: …; the rover is in HOLD"), which it
  does only once a heartbeat from the vehicle shows HOLD;
- *exit*: the process has exited (record written), with its exit code.

The simulated rover runs at speedup 1, so its heartbeat comes once a second of wall time, as a
real vehicle's does: confirming HOLD waits for the next one. With ``--loss`` every packet is
lost with that probability, both ways (the run repeats HOLD every second until it is seen).

    python benchmarks/stop_latency.py                    # 20 trials on a clean link, 20 at 30% loss
    python benchmarks/stop_latency.py --trials 5 --loss 0.3 --signal SIGHUP
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from sitl import SimulatedRover, SitlConfig
from sitl.faults import FaultConfig

HOLD, AUTO = 4, 10


@dataclass
class Trial:
    hold_s: float | None  # signal -> the vehicle in HOLD
    confirmed_s: float | None  # signal -> the run's verdict line
    exit_s: float  # signal -> the process has exited
    code: int
    held_at_end: bool  # the vehicle is in HOLD after the process has exited


def _rover(loss: float, seed: int) -> SimulatedRover:
    map_ = load_example("field")
    assert map_.origin is not None and map_.start is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    rover = SimulatedRover(SitlConfig(
        listen=("tcp:127.0.0.1:0",), home=(float(lat), float(lon), map_.origin.alt_m, 0.0),
        speedup=1.0, ekf_delay_s=0.5, boot_s=0.2, storage_ready_s=0.0, field_map=map_,
        params={"WP_RADIUS": 1.0}, faults=FaultConfig(loss=loss, seed=seed)))
    rover.start()
    return rover


def one_trial(signum: int, loss: float, seed: int, timeout_s: float = 120.0) -> Trial | None:
    """One run stopped by ``signum`` once it drives; ``None`` when it never began driving
    (the figures are about stopping, not about starting through loss)."""
    rover = _rover(loss, seed)
    record = Path(tempfile.mkdtemp(prefix="stop-latency-")) / "rec"
    process = subprocess.Popen(
        [sys.executable, "-m", "rover_nfs.cli.main", "run", "example:field", "--connect",
         rover.endpoints[0], "--record", str(record), "--quiet", "--retries", "20"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    confirmed: list[float] = []

    def read_verdict() -> None:
        assert process.stdout is not None
        for line in process.stdout:
            if "the rover is in HOLD" in line and not confirmed:
                confirmed.append(time.monotonic())

    reader = threading.Thread(target=read_verdict, daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + timeout_s
        while not (rover.state.mode == AUTO and rover.state.speed_m_s > 0.5):
            if process.poll() is not None or time.monotonic() > deadline:
                return None
            time.sleep(0.005)
        time.sleep(0.5)  # well under way
        sent_s = time.monotonic()
        process.send_signal(signum)
        hold_s = None
        while process.poll() is None and time.monotonic() < sent_s + 60:
            if hold_s is None and rover.state.mode == HOLD:
                hold_s = time.monotonic() - sent_s
            time.sleep(0.001)
        process.wait(timeout=60)
        exit_s = time.monotonic() - sent_s
        reader.join(timeout=5)
        return Trial(hold_s, confirmed[0] - sent_s if confirmed else None, exit_s,
                     process.returncode, rover.state.mode == HOLD)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        rover.stop()


def _figures(values: list[float | None]) -> str:
    seen = [v for v in values if v is not None]
    if not seen:
        return "none"
    missing = len(values) - len(seen)
    text = f"median {statistics.median(seen):.2f} s, max {max(seen):.2f} s"
    return text + (f" ({missing} not seen)" if missing else "")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--loss", type=float, action="append",
                        help="packet loss both ways (repeatable; default: 0 and 0.3)")
    parser.add_argument("--signal", default="SIGTERM", choices=["SIGTERM", "SIGINT", "SIGHUP"])
    args = parser.parse_args()
    signum = getattr(signal, args.signal)
    for loss in args.loss or [0.0, 0.3]:
        trials: list[Trial] = []
        skipped = 0
        for i in range(args.trials):
            trial = one_trial(signum, loss, seed=i)
            if trial is None:
                skipped += 1
            else:
                trials.append(trial)
        codes = sorted({t.code for t in trials})
        print(f"{args.signal} mid-drive, loss {loss:.0%}, {len(trials)} trials"
              + (f" ({skipped} never began driving)" if skipped else "") + ":")
        print(f"  HOLD entered:   {_figures([t.hold_s for t in trials])}")
        print(f"  HOLD confirmed: {_figures([t.confirmed_s for t in trials])}")
        print(f"  process exited: {_figures([t.exit_s for t in trials])}, exit codes {codes}")
        held = sum(t.held_at_end for t in trials)
        print(f"  rover in HOLD at the end: {held} of {len(trials)}")


if __name__ == "__main__":
    main()
