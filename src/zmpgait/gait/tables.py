"""Every single-direction speed table of rUNSWift 2005's walk calibration, with its peak.

rUNSWift's 2005 code release keeps, per robot, the tables its calibration tool
wrote (``base/walkBase/data/<robot>/raw*.dat``): for each raw walk command, the
speed the robot reached walking at a beacon, timed over a measured distance or
through a full turn (``base/walkBase/calWalk.cpp``). The rows past a table's
peak are there too, most of them commented out by the team before it fitted
its calibration curves. This module holds all of them
(``data/runswift2005_tables.json``, made from the release by
``python -m zmpgait.gait.tables RELEASE_DIR``) with what each file's header and
walk make of its units:

- **Normal walk** (``NormalWalk.cc``, 40 frames of 8 ms per half step, a
  0.64 s cycle): the raw command is the paw's half stroke in mm (fc, sc, tc);
  the stored figure is per cycle, cm or degrees (the turn headers say cm/step;
  the figures are degrees, each timed through 360°).
- **Normal grab turn** (25 frames, 0.4 s): degrees per second.
- **Skelliptical PG22** (``SkellipticalWalk.cc`` ``wpPG22``, 22 frames, 0.352 s):
  the raw command is the stride in cm (turn: degrees); the stored figure is
  per second, cm/s or deg/s, although five headers say cm/step (the team's
  own fits in ``SkellipticalWalk.cc`` reproduce only with per second × 0.352 s).
- **FastForward** (``wpFastForward``): raw stride in cm, cm/s stored.
- **Skelliptical PG31** (the walk's default set, 31 frames, 0.496 s): raw
  stride in cm; per cycle stored. No header names the set: it is inferred from
  the dates, the command ranges and the team's PG31 fits, which these tables
  come within 1-8 % of.

Speeds are magnitudes in the table's direction (mm/s, or deg/s for turns);
commands are as the file writes them (right and clockwise tables of the
Normal walk store positive magnitudes, the Skelliptical ones negative
commands).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

DIRECTIONS = ("forward", "backward", "left", "right", "turn-ccw", "turn-cw")
WALKS = {
    "normal": ("Normal walk, PG 40 (0.64 s cycle)", 0.64, "mm"),
    "normal-grab": ("Normal walk's grab turn, PG 25 (0.4 s cycle)", 0.40, "mm"),
    "pg22": ("Skelliptical walk, PG22 set (0.352 s cycle)", 0.352, "cm"),
    "fastforward": ("Skelliptical walk, FastForward set (0.352 s cycle in the code; its "
                    "speeds are per second)", 0.352, "cm"),
    "pg31": ("Skelliptical walk, PG31 default set (0.496 s cycle; inferred)", 0.496, "cm"),
}
"""Walk key -> (what it is, its cycle [s], the unit of its raw stride command)."""

_N, _G, _P22, _FF, _P31 = "normal", "normal-grab", "pg22", "fastforward", "pg31"
FILES: dict[str, tuple[str, str, str, str]] = {
    # robot/file: (walk, direction, stored as "cycle" or "second", note on the header)
    "4d35/rawForward.dat": (_N, "forward", "cycle", ""),
    "4d35/rawLeft.dat": (_N, "left", "cycle", ""),
    "4d35/rawRight.dat": (_N, "right", "cycle", ""),
    "4d35/rawTurnCCW.dat": (_N, "turn-ccw", "cycle", "header says cm/step: degrees per cycle"),
    "4d35/rawTurnCW.dat": (_N, "turn-cw", "cycle", "header says cm/step: degrees per cycle"),
    "5478/rawForward.dat": (_N, "forward", "cycle", ""),
    "5478/rawTurnCCW.dat": (_N, "turn-ccw", "cycle", "header says cm/step: degrees per cycle"),
    "5466/rawForward.dat": (_N, "forward", "cycle", ""),
    "5466/rawLeft.dat": (_N, "left", "cycle", "rows 'N 0' without a time: not measured"),
    "5457/rawForward.dat": (_N, "forward", "cycle",
                            "its distance column gives speeds 1.7-6 % above its per-cycle "
                            "column at some rows; the per-cycle column is used"),
    "5457/rawLeft.dat": (_N, "left", "cycle", ""),
    "5457/rawRight.dat": (_N, "right", "cycle", ""),
    "5457/rawTurnCCW.dat": (_N, "turn-ccw", "cycle", "degrees per cycle"),
    "5457/rawTurnCW.dat": (_N, "turn-cw", "cycle", "degrees per cycle"),
    "5457/rawGrabTurnCCW.dat": (_G, "turn-ccw", "second", "header says cm/sec: deg/s"),
    "5457/rawGrabTurnCW.dat": (_G, "turn-cw", "second", "deg/s"),
    "1000/rawForward.dat": (_P22, "forward", "second",
                            "header says cm/step: cm/s (4f15/rawForward.dat is the same file)"),
    "1000/rawBackward.dat": (_P22, "backward", "second", "header says cm/step: cm/s"),
    "1000/rawLeft.dat": (_P22, "left", "second", "header says cm/step: cm/s"),
    "1000/rawRight.dat": (_P22, "right", "second", "header says cm/step: cm/s"),
    "1000/rawTurnCCW.dat": (_P22, "turn-ccw", "second", "header says cm/step: deg/s"),
    "1000/rawTurnCW.dat": (_P22, "turn-cw", "second",
                           "header says 'turn CC ... (cm/sec)': clockwise, deg/s"),
    "4f15/rawLeft.dat": (_P22, "left", "second", ""),
    "4f15/rawRight.dat": (_P22, "right", "second", ""),
    "4f15/rawTurnCCW.dat": (_P22, "turn-ccw", "second", ""),
    "4f15/rawTurnCW.dat": (_P22, "turn-cw", "second", ""),
    "1000/rawFFForward.dat": (_FF, "forward", "second", "cm/s"),
    "544b/rawForward.dat": (_P31, "forward", "cycle", ""),
    "544b/rawLeft.dat": (_P31, "left", "cycle", ""),
    "544b/rawRight.dat": (_P31, "right", "cycle",
                          "its four commented rows (5-6.5) write the right stride without "
                          "its minus sign"),
    "5478/rawForwardJosh.dat": (_P31, "forward", "cycle", ""),
    "5478/rawLeft.dat": (_P31, "left", "cycle", "(5478/rawSideways.dat repeats it)"),
    "5478/rawRight.dat": (_P31, "right", "cycle", "(5478/rawSideways.dat repeats it)"),
    "5478/rawCCW.dat": (_P31, "turn-ccw", "cycle", "degrees per cycle"),
    "5478/rawCW.dat": (_P31, "turn-cw", "cycle", "degrees per cycle"),
    "5473/rawFwd.dat": (_P31, "forward", "cycle", ""),
    "5473/rawLeft.dat": (_P31, "left", "cycle", "header says 'Fwd Only'"),
    "5473/rawTurnCCW.dat": (_P31, "turn-ccw", "cycle", "header says cm/step: degrees per cycle"),
    "5473/rawTurnCW.dat": (_P31, "turn-cw", "cycle",
                           "header says 'turn CCW ... (cm/step)': clockwise, degrees per cycle"),
    "5458/rawSKETurnCCW.dat": (_P31, "turn-ccw", "cycle", "degrees per cycle"),
}
"""Every single-direction table of the release that this module reads. Left
out: 4f15/rawForward.dat and 5478/rawSideways.dat (copies of others), the
FastForward turn-while-walking tables (5458/rawFFForwardTurn*.dat) and the
combined forward-and-turn files of 5478 (two commands at once)."""


HELD_OUT_ROBOTS: dict[str, str] = {"normal": "5457", "pg22": "4f15", "pg31": "5473"}
"""Per walk timed on more than one robot, the robot whose tables are held out of
any fit (chosen before fitting): every table of that robot is predicted, not
fitted, so a held-out table tests another robot of the same walk as well as the
strides. The Normal walk's 5457 (five tables, one of the three forward
robots), PG22's 4f15 (four tables; 1000's six are fitted), PG31's 5473 (four
tables). The grab turn and FastForward were timed on one robot only: fitted."""


@dataclass(frozen=True)
class Point:
    """One row: the raw command, the published speed (a magnitude in the
    table's direction: mm/s, or deg/s for turns), its line in the file, and
    whether the team commented it out."""

    command: float
    speed: float
    line: int
    commented: bool


@dataclass(frozen=True)
class Table:
    """One robot's table of one walk in one direction."""

    robot: str
    file: str
    walk: str
    direction: str
    header: tuple[str, ...]
    note: str
    points: tuple[Point, ...]

    @property
    def name(self) -> str:
        return f"{self.robot}/{self.file}"

    @property
    def role(self) -> str:
        """``held-out`` for the tables of :data:`HELD_OUT_ROBOTS`, else ``fit``."""
        return "held-out" if HELD_OUT_ROBOTS.get(self.walk) == self.robot else "fit"

    @property
    def unit(self) -> str:
        return "deg/s" if self.direction.startswith("turn") else "mm/s"

    @property
    def peak(self) -> Point:
        """The fastest row (commented rows included)."""
        return max(self.points, key=lambda p: p.speed)

    def past_peak(self) -> tuple[Point, ...]:
        """Rows with a larger command (in size) than the peak's."""
        return tuple(p for p in self.points if abs(p.command) > abs(self.peak.command))

    @property
    def fall(self) -> float:
        """How far the table falls past its peak, a share of the peak (0: no rows
        past it, or none slower)."""
        past = self.past_peak()
        if not past:
            return 0.0
        return max(0.0, 1.0 - min(p.speed for p in past) / self.peak.speed)


def parse_rows(text: str) -> tuple[tuple[str, ...], list[tuple[int, bool, list[float]]]]:
    """The header (comment lines that are not data) and the data rows
    ``(line, commented, numbers)`` of a table file; an inline ``#...`` after a
    row's numbers is dropped."""
    header, rows = [], []
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        commented = line.startswith("#")
        body = line.lstrip("#").split("#")[0].split()
        try:
            numbers = [float(x) for x in body]
        except ValueError:
            numbers = []
        if len(numbers) >= 1 and (len(numbers) >= 2 or commented):
            rows.append((n, commented, numbers))
        elif commented:
            header.append(line)
    return tuple(header), rows


def table_from_text(name: str, text: str) -> Table:
    """The table ``name`` (a key of :data:`FILES`) from its file's text."""
    walk, direction, stored, note = FILES[name]
    period = WALKS[walk][1]
    header, rows = parse_rows(text)
    scale = (10.0 if direction[:4] != "turn" else 1.0) / (period if stored == "cycle" else 1.0)
    points = []
    for line, commented, numbers in rows:
        if len(numbers) < 2:
            continue  # a command with no figure: never measured
        if numbers[1] == 0 and len(numbers) == 2 and name == "5466/rawLeft.dat":
            continue  # 'N 0': not measured (note)
        points.append(Point(numbers[0], abs(numbers[1]) * scale, line, commented))
    robot, file = name.split("/")
    return Table(robot, file, walk, direction, header, note, tuple(points))


def import_release(root: str | Path) -> list[dict]:
    """Every table of :data:`FILES` read from a checkout of the release
    (``root/base/walkBase/data/...``), as the packaged JSON holds them."""
    out = []
    for name in FILES:
        text = (Path(root) / "base" / "walkBase" / "data" / name).read_text()
        t = table_from_text(name, text)
        out.append({"robot": t.robot, "file": t.file, "walk": t.walk, "direction": t.direction,
                    "header": list(t.header), "note": t.note,
                    "points": [[p.command, round(p.speed, 6), p.line, p.commented]
                               for p in t.points]})
    return out


@cache
def tables() -> tuple[Table, ...]:
    """Every table of the release (packaged data), in :data:`FILES` order."""
    text = resources.files("zmpgait.gait").joinpath("data/runswift2005_tables.json").read_text()
    return tuple(
        Table(d["robot"], d["file"], d["walk"], d["direction"], tuple(d["header"]), d["note"],
              tuple(Point(float(c), float(s), int(n), bool(k)) for c, s, n, k in d["points"]))
        for d in json.loads(text)["tables"])


if __name__ == "__main__":  # python -m zmpgait.gait.tables RELEASE_DIR > data/...json
    if len(sys.argv) != 2:
        sys.exit("usage: python -m zmpgait.gait.tables RUNSWIFT_2005_RELEASE_DIR")
    json.dump({"source": "rUNSWift 2005 code release, base/walkBase/data/<robot>/raw*.dat",
               "points": "[raw command, speed (mm/s or deg/s, a magnitude), line, commented]",
               "tables": import_release(sys.argv[1])}, sys.stdout, indent=1)
    sys.stdout.write("\n")
