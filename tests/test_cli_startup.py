"""What a one-shot command loads: only its own subcommand's module (the parser is built for the
command named), so that ``rover-nfs plan`` starts without the link, pymavlink, the simulated
rover or scipy (only the order of several goals needs it); ``--help`` and a misspelt command
still know every subcommand."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

from rover_nfs.cli.main import SUBCOMMANDS, build_parser

_PROBE = """
import contextlib, io, sys
from rover_nfs.cli.main import main
with contextlib.redirect_stdout(io.StringIO()):
    code = main(["plan", "example:paper", "--json"])
heavy = sorted(m for m in sys.modules
               if m.startswith(("rover_nfs.link", "rover_nfs.run", "sitl", "pymavlink",
                                "scipy")))
print(code, heavy)
"""


def test_a_one_shot_plan_loads_neither_the_link_nor_the_simulated_rover() -> None:
    result = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                            timeout=60, check=True)
    assert result.stdout.strip() == "0 []"


def _commands(parser: Any) -> list[str]:
    return list(parser._subparsers._group_actions[0].choices)


def test_the_whole_parser_knows_every_subcommand() -> None:
    assert _commands(build_parser()) == list(SUBCOMMANDS)
    assert _commands(build_parser("plan")) == ["plan"]


_LOCAL_PROBE = """
import contextlib, io, sys
from rover_nfs.cli.main import main
with contextlib.redirect_stdout(io.StringIO()):
    code = main(["plan", sys.argv[1], "--json"])
print(code, "pymap3d" in sys.modules)
"""


def test_a_plan_in_local_metres_does_not_load_the_geodesy_library(tmp_path: Any) -> None:
    # Latitude and longitude come into it only when the map has a geographic origin.
    from rover_nfs.maps.io import save_map
    from rover_nfs.testing import random_field

    path = tmp_path / "field.json"
    map_ = random_field(5, seed=1)
    assert map_.origin is None
    save_map(map_, path)
    result = subprocess.run([sys.executable, "-c", _LOCAL_PROBE, str(path)], capture_output=True,
                            text=True, timeout=60, check=True)
    assert result.stdout.strip() == "0 False"
