"""Launch a user's own ArduPilot Rover SITL binary in place of the built-in simulator.

``ArduPilotSitl`` starts ``ardurover`` (built with ``./waf configure --board sitl && ./waf
rover``) as a child process with ArduPilot's own options: ``-S`` (synthetic clock),
``--model rover``, ``--home``, ``--speedup``, ``--defaults`` and ``--serial0 tcp:PORT``
(ArduPilot's MAVLink console on that TCP port, as ``sim_vehicle.py`` sets up). It waits until
the port accepts connections, and stops the process on :meth:`stop` (SIGTERM, then SIGKILL).
ArduPilot writes its ``eeprom.bin`` and logs into its working directory, a fresh temporary
directory unless ``workdir`` is given, so runs do not leak parameters into each other.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType

__all__ = ["ARDUPILOT_BIN_ENV", "ArduPilotConfig", "ArduPilotSitl", "ArduPilotSitlError"]

#: Environment variable naming the ArduPilot Rover SITL binary.
ARDUPILOT_BIN_ENV = "ARDUPILOT_SITL_BIN"


class ArduPilotSitlError(RuntimeError):
    """The ArduPilot SITL binary is missing, would not start, or never opened its port."""


@dataclass(frozen=True)
class ArduPilotConfig:
    """How to start ArduPilot SITL."""

    #: Path of the ``ardurover`` SITL binary.
    binary: Path
    #: Home: latitude and longitude (degrees), altitude (m), heading (degrees).
    home: tuple[float, float, float, float]
    #: TCP port on 127.0.0.1 for the MAVLink console (serial0); 0 picks a free one.
    port: int = 5760
    #: Simulated seconds per wall second.
    speedup: float = 1.0
    #: Parameter files (``--defaults``), e.g. ArduPilot's Tools/autotest/default_params/rover.parm.
    defaults: tuple[Path, ...] = ()
    #: Working directory for eeprom.bin and logs; ``None``: a temporary directory.
    workdir: Path | None = None
    #: Seconds to wait for the port to accept connections.
    start_timeout_s: float = 30.0
    extra_args: tuple[str, ...] = field(default=())


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class ArduPilotSitl:
    """A running ArduPilot SITL process (a context manager)."""

    def __init__(self, config: ArduPilotConfig) -> None:
        self.config = config
        self.port = config.port or _free_port()
        self._process: subprocess.Popen[bytes] | None = None
        self._tempdir: str | None = None

    @property
    def endpoint(self) -> str:
        """The connection string a ground station uses: ``tcp:127.0.0.1:PORT``."""
        return f"tcp:127.0.0.1:{self.port}"

    def command(self, workdir: Path) -> list[str]:
        """The command line that starts the binary (for logs and tests)."""
        c = self.config
        lat, lon, alt, heading = c.home
        args = [
            str(c.binary), "-S", "--model", "rover", "--speedup", f"{c.speedup:g}",
            "--home", f"{lat!r},{lon!r},{alt:g},{heading:g}",
            "--serial0", f"tcp:{self.port}", "-I", "0",
        ]
        if c.defaults:
            args += ["--defaults", ",".join(str(p) for p in c.defaults)]
        return args + list(c.extra_args)

    def start(self) -> ArduPilotSitl:
        binary = self.config.binary
        if not binary.is_file() or not os.access(binary, os.X_OK):
            raise ArduPilotSitlError(f"{binary}: not an executable ArduPilot SITL binary")
        for path in self.config.defaults:
            if not path.is_file():
                raise ArduPilotSitlError(f"{path}: parameter file not found")
        if self.config.workdir is None:
            self._tempdir = tempfile.mkdtemp(prefix="ardupilot-sitl-")
            workdir = Path(self._tempdir)
        else:
            workdir = self.config.workdir
        try:
            self._process = subprocess.Popen(
                self.command(workdir), cwd=workdir, stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
            )
        except OSError as error:
            self.stop()
            raise ArduPilotSitlError(f"cannot start {binary}: {error}") from None
        deadline = time.monotonic() + self.config.start_timeout_s
        process = self._process
        while time.monotonic() < deadline:
            if process.poll() is not None:
                err = (process.stderr.read() if process.stderr else b"")[-400:]
                self.stop()
                raise ArduPilotSitlError(
                    f"{binary} exited with code {process.returncode}: "
                    f"{err.decode(errors='replace').strip()}"
                )
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                    # ArduPilot serves one client on serial0; this probe has gone again.
                    return self
            except OSError:
                time.sleep(0.2)
        self.stop()
        raise ArduPilotSitlError(
            f"{binary} did not open tcp:127.0.0.1:{self.port} within "
            f"{self.config.start_timeout_s:g} s"
        )

    def stop(self) -> None:
        """Stop the process (SIGTERM, then SIGKILL after 5 s) and remove the temporary dir."""
        process, self._process = self._process, None
        if process is not None and process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=5.0)
        if process is not None and process.stderr is not None:
            process.stderr.close()
        if self._tempdir is not None:
            shutil.rmtree(self._tempdir, ignore_errors=True)
            self._tempdir = None

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def __enter__(self) -> ArduPilotSitl:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()


def binary_from_env(
    explicit: str | None, environ: Mapping[str, str] | None = None
) -> Path | None:
    """The binary named by ``--ardupilot``, else by ``$ARDUPILOT_SITL_BIN``, else ``None``."""
    if explicit:
        return Path(explicit)
    env = environ if environ is not None else os.environ
    value = env.get(ARDUPILOT_BIN_ENV)
    return Path(value) if value else None
