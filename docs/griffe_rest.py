"""A griffe extension for the API pages: the codebase's docstrings are plain prose with a few
reStructuredText habits, which Markdown would misread. Before mkdocstrings renders a docstring,
this turns

- doctest examples (``>>>`` lines and their output) into fenced ``pycon`` blocks, which Markdown
  would otherwise take for nested quotes and their ``[...]`` output for reference links (after
  numpy-style sections, into an ``Examples`` section, so that they are not read as the last
  section's entries);
- ``::`` literal blocks (the indented block after a line ending in ``::``) into fenced blocks;
- roles such as :func:`~rover_nfs.plan` into code spans of the name as reST shows it
  (``plan`` with the ``~``, the full path without).

The docstrings in the package stay as they are: doctests run them, and ``help()`` shows them.
Loaded by mkdocs.yml (``extensions`` of the python handler); used for the site alone.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(
    r":(?:py:)?(?:func|class|meth|mod|data|attr|exc|obj|const|ref|term):`(~?)([^`]+)`"
)


_UNDERLINE = re.compile(r"^\s*-{3,}\s*$")


def _role(match: re.Match[str]) -> str:
    short, target = match.groups()
    if "<" in target:  # `title <target>`: reST shows the title
        return f"`{' '.join(target.split('<')[0].split())}`"
    return f"`{target.rsplit('.', 1)[-1] if short else target}`"


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _fence(lines: list[str], language: str) -> list[str]:
    depth = min((_indent(line) for line in lines if line.strip()), default=0)
    return [f"```{language}", *(line[depth:] for line in lines), "```"]


def markdown_of(text: str) -> str:
    """``text`` (a docstring) with its doctests and literal blocks fenced and its roles as code."""
    lines = text.splitlines()
    out: list[str] = []
    section: str | None = None  # the numpy section the line is in, if any
    fenced = False  # inside a fenced block already (a docstring seen twice stays as it is)
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("```"):
            fenced = not fenced
        if fenced or line.lstrip().startswith("```"):
            out.append(line)
            i += 1
            continue
        if _UNDERLINE.match(line) and out and out[-1].strip():
            section = out[-1].strip()
        if line.lstrip().startswith(">>>"):
            block = []
            while i < len(lines) and lines[i].strip():
                block.append(lines[i])
                i += 1
            if section is None:
                out += _fence(block, "pycon")
            else:  # after numpy sections: an Examples section of its own, which griffe renders
                if section != "Examples":
                    out += ["Examples", "--------"]
                    section = "Examples"
                out += block
            continue
        if line.rstrip().endswith("::") and not line.lstrip().startswith(("..", "`")):
            base = _indent(line)
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            block = []
            while j < len(lines) and (not lines[j].strip() or _indent(lines[j]) > base):
                block.append(lines[j])
                j += 1
            while block and not block[-1].strip():
                block.pop()
            if block:
                head = line.rstrip()[:-2].rstrip()
                lead = head + ":" if head else ""
                out += [lead, "", *_fence(block, "text"), ""]
                i = j
                continue
        out.append(line)
        i += 1
    # Roles last, on the text outside fences: one may span a line break.
    parts = re.split(r"(^\s*```.*?^\s*```[^\n]*$)", "\n".join(out), flags=re.MULTILINE | re.DOTALL)
    return "".join(p if k % 2 else _ROLE.sub(_role, p) for k, p in enumerate(parts))


class RestToMarkdown(griffe.Extension):
    """Rewrites every docstring the API pages load (see the module's docstring)."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown_of(obj.docstring.value)
