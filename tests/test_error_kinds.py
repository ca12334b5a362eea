"""Exit codes live in the CLI alone: every error the package raises on purpose carries a kind,
and ``rover_nfs.cli.exit_codes`` gives each kind its own code, documented in the help."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import rover_nfs
from rover_nfs.cli.exit_codes import EXIT_CODES, ExitCode, exit_code_for
from rover_nfs.cli.main import error_exit_code
from rover_nfs.errors import ErrorKind, RoverNfsError


def error_classes() -> list[type[RoverNfsError]]:
    found: dict[str, type[RoverNfsError]] = {}
    for info in pkgutil.walk_packages(rover_nfs.__path__, "rover_nfs."):
        module = importlib.import_module(info.name)
        for _name, value in inspect.getmembers(module, inspect.isclass):
            if issubclass(value, RoverNfsError) and value.__module__ == module.__name__:
                found[f"{value.__module__}.{value.__qualname__}"] = value
    return list(found.values())


def test_every_kind_has_its_own_exit_code() -> None:
    assert set(EXIT_CODES) == set(ErrorKind)
    codes = list(EXIT_CODES.values())
    assert len(set(codes)) == len(codes)
    assert ExitCode.OK not in codes and ExitCode.INTERNAL_ERROR not in codes
    assert ExitCode.USAGE not in codes  # argparse's own


def test_every_error_raised_on_purpose_has_a_kind_or_is_a_bug() -> None:
    classes = error_classes()
    assert len(classes) >= 12
    without = {c.__qualname__ for c in classes if c.kind is None}
    # RoverNfsError itself, and a transfer used against its state: no input can cause that.
    assert without == {"RoverNfsError", "TransferStateError"}
    for cls in classes:
        assert not hasattr(cls, "exit_code"), f"{cls.__qualname__} carries an exit code"


def test_the_cli_maps_errors_by_kind() -> None:
    from rover_nfs.errors import LinkError, NoRouteError
    from rover_nfs.mission.errors import VerifyError
    from rover_nfs.run.position import VehiclePositionError

    assert error_exit_code(LinkError("x")) is ExitCode.LINK_ERROR
    assert error_exit_code(NoRouteError("x")) is ExitCode.NO_ROUTE
    assert error_exit_code(VerifyError("x")) is ExitCode.VERIFY_FAILED
    assert error_exit_code(VehiclePositionError("x")) is ExitCode.VEHICLE_POSITION
    assert error_exit_code(RoverNfsError("x")) is ExitCode.INTERNAL_ERROR
    assert exit_code_for(None) is ExitCode.INTERNAL_ERROR
