"""The documentation keeps up with the code: the API pages list every public name, each command
has its page with every option, both exit-code tables hold every code, and the README's links
to the site point at pages that exist. (``mkdocs build --strict`` in ``.ci/run`` checks that the
pages render and their references resolve; these checks need no MkDocs.)
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

import rover_nfs
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import SUBCOMMANDS, build_parser

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
#: The subpackages with an API page of their own (docs/reference/NAME.md).
REFERENCE_PAGES = {"rover_nfs.run": "run", "rover_nfs.link": "link",
                   "rover_nfs.mission": "mission", "rover_nfs.maps": "maps",
                   "rover_nfs.planning": "planning", "rover_nfs.protocol": "protocol",
                   "sitl": "sitl"}


def read(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def test_the_api_page_lists_every_public_name() -> None:
    page = read(DOCS / "reference" / "index.md")
    assert "::: rover_nfs\n" in page
    listed = set(re.findall(r"^\s+- (\S+)$", page, flags=re.MULTILINE))
    assert listed == set(rover_nfs.__all__), (
        f"missing: {sorted(set(rover_nfs.__all__) - listed)}, "
        f"not public: {sorted(listed - set(rover_nfs.__all__))}")


@pytest.mark.parametrize("module", sorted(REFERENCE_PAGES))
def test_each_main_subpackage_has_an_api_page(module: str) -> None:
    page = DOCS / "reference" / f"{REFERENCE_PAGES[module]}.md"
    assert f"::: {module}\n" in read(page)
    assert f"reference/{page.name}" in read(ROOT / "mkdocs.yml")


def subcommand_parsers() -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in build_parser()._actions
                  if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_each_command_has_a_page_with_every_option(command: str) -> None:
    page = read(DOCS / "commands" / f"{command}.md")
    assert page.startswith(f"# rover-nfs {command}\n")
    assert f"commands/{command}.md" in read(ROOT / "mkdocs.yml")
    options = [option for action in subcommand_parsers()[command]._actions
               if action.help != argparse.SUPPRESS
               for option in action.option_strings if option.startswith("--")]
    missing = [o for o in options if o != "--help" and not re.search(rf"`{o}\b", page)]
    assert not missing, f"docs/commands/{command}.md does not describe {missing}"


def exit_table_codes(text: str) -> set[int]:
    return {int(code) for code in re.findall(r"^\| (\d+) \|", text, flags=re.MULTILINE)}


@pytest.mark.parametrize("path", ["README.md", "docs/guide/exit-codes.md"])
def test_the_exit_code_tables_hold_every_code(path: str) -> None:
    assert exit_table_codes(read(ROOT / path)) == {int(code) for code in ExitCode}


def test_the_readme_links_only_to_pages_that_exist() -> None:
    links = re.findall(r"\]\((docs/[^)#]+)", read(ROOT / "README.md"))
    assert links, "the README links to no documentation page"
    assert [link for link in links if not (ROOT / link).is_file()] == []


def test_the_api_pages_render_doctests_literal_blocks_and_roles_as_markdown() -> None:
    pytest.importorskip("griffe", reason="the [docs] extra is not installed")
    import importlib.util
    spec = importlib.util.spec_from_file_location("griffe_rest", DOCS / "griffe_rest.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    docstring = ("The outcome of :meth:`VehicleLink.upload\n"
                 "    <rover_nfs.link.VehicleLink.upload>`, :func:`~rover_nfs.plan`.\n\n"
                 "Use::\n\n    :class:`kept` as it is\n\n"
                 ">>> [1, 2]\n[1, 2]\n\nParameters\n----------\nx\n    a value\n\n>>> x\n1\n")
    markdown = module.markdown_of(docstring)
    assert markdown == (
        "The outcome of `VehicleLink.upload`, `plan`.\n\nUse:\n\n```text\n:class:`kept` as it is\n"
        "```\n\n```pycon\n>>> [1, 2]\n[1, 2]\n```\n\nParameters\n----------\nx\n    a value\n\n"
        "Examples\n--------\n>>> x\n1")
    assert module.markdown_of(markdown) == markdown  # a docstring loaded twice stays as it is
