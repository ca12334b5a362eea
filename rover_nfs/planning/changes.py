"""What preparing a map changed about it, said per group of obstacles and summed up per kind.

Preparation merges obstacles that touch after inflation, and NFS plans around convex hulls;
each such change is a :class:`MapChange` naming the obstacles it concerns. An orchard of
10,000 trees brings hundreds of them, so :func:`summarise` turns them into one line per kind,
with counts and a few examples; the changes themselves stay available, one by one.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

from rover_nfs.text import short_number

__all__ = ["ChangeKind", "MapChange", "summarise"]

#: How many groups a summary line names as examples.
EXAMPLES = 3


class ChangeKind(enum.StrEnum):
    """The kinds of change preparation makes."""

    MERGED = "merged"  #: obstacles that touch or overlap after inflation, merged into one
    HULL = "hull"  #: a non-convex obstacle that NFS sees as its convex hull
    HULLS_MERGED = "hulls-merged"  #: convex hulls that overlap, one obstacle for NFS
    POCKETS = "boundary-pockets"  #: a non-convex boundary that NFS sees as its hull and pockets


@dataclass(frozen=True)
class MapChange:
    """One change, for one group of obstacles (``obstacle_ids``, as the map names them)."""

    kind: ChangeKind
    obstacle_ids: tuple[str, ...]
    #: The change said for this group alone, as a sentence.
    message: str

    @property
    def label(self) -> str:
        return "+".join(self.obstacle_ids)

    def to_json(self) -> dict[str, object]:
        return {"kind": self.kind.value, "obstacles": list(self.obstacle_ids),
                "message": self.message}


def _examples(changes: Sequence[MapChange]) -> str:
    shown = ", ".join(c.label for c in changes[:EXAMPLES])
    return f"e.g. {shown}" if len(changes) > EXAMPLES else shown


def summarise(changes: Sequence[MapChange], clearance_m: float) -> list[str]:
    """One line per kind of change: the change's own message when there is one of its kind,
    else the count of groups and of obstacles, with a few groups as examples.

    >>> merged = [MapChange(ChangeKind.MERGED, (f"t-{i}", f"t-{i + 1}"), "...")
    ...           for i in range(0, 8, 2)]
    >>> head, tail = summarise(merged, 1.0)[0].split("; ")
    >>> head
    '4 groups of obstacles touch or overlap after inflation by 1 m (8 obstacles'
    >>> tail.split(")")[0]
    'e.g. t-0+t-1, t-2+t-3, t-4+t-5'
    """
    lines = []
    for kind in ChangeKind:
        of_kind = [c for c in changes if c.kind is kind]
        if len(of_kind) == 1:
            lines.append(of_kind[0].message)
        if len(of_kind) <= 1:
            continue
        groups = f"{len(of_kind):,}"
        members = f"{sum(len(c.obstacle_ids) for c in of_kind):,} obstacles"
        if kind is ChangeKind.MERGED:
            lines.append(
                f"{groups} groups of obstacles touch or overlap after inflation by "
                f"{short_number(clearance_m)} m ({members}; {_examples(of_kind)}): each group is "
                "merged into one (the gaps between them are too narrow to drive)")
        elif kind is ChangeKind.POCKETS:  # one boundary: never more than one change
            lines.extend(c.message for c in of_kind)
        elif kind is ChangeKind.HULL:
            lines.append(
                f"{groups} obstacles are not convex ({_examples(of_kind)}): NFS plans around "
                "their convex hulls (the exact planner uses their true shapes)")
        else:
            lines.append(
                f"convex hulls overlap in {groups} groups ({members}; {_examples(of_kind)}): "
                "NFS treats each group as one obstacle")
    return lines
