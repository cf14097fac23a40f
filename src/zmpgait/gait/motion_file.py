"""Motion files: a :class:`~zmpgait.gait.motion.Motion` written and read as a
Tekkotsu MotionSequence or a CSV table (the formats of :mod:`zmpgait.gait.motion`)."""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from zmpgait.errors import ParameterError
from zmpgait.gait.motion import ALL_OUTPUTS, FRAME, FRAME_MS, OUTPUTS, Motion
from zmpgait.gait.params import GaitParams

# -- writing ---------------------------------------------------------------


def _header(motion: Motion, comments: Sequence[str], gait: GaitParams | None) -> list[str]:
    lines = [f"# zmpgait: {k} {v}" for k, v in motion.meta.items() if k != "gait_toml"]
    lines += [f"# {c}" if c else "#" for c in comments]
    if gait is not None:
        from zmpgait.gait.io import dump_gait

        lines += [GAIT_PREFIX + line for line in dump_gait(gait).splitlines()]
    return lines


def write_tekkotsu(motion: Motion, comments: Sequence[str] = (),
                   gait: GaitParams | None = None) -> str:
    """A Tekkotsu MotionSequence: ``#MSq``, the header comments, ``radians``,
    every frame's 12 leg targets (``setTime 0`` first, ``advanceTime 8`` between
    frames, as Tekkotsu's own writer does), ``#END``; ``gait`` in the header
    (:data:`GAIT_PREFIX` lines), where given."""
    out = ["#MSq", *_header(motion, comments, gait), "radians", "setTime\t0"]
    for i, row in enumerate(motion.frames):
        if i:
            out.append(f"advanceTime\t{FRAME_MS}")
        out.extend(f"{name}\t{v:.9g}" for name, v in zip(OUTPUTS, row, strict=True))
    out.append("#END")
    return "\n".join(out) + "\n"


def write_csv(motion: Motion, comments: Sequence[str] = (),
              gait: GaitParams | None = None) -> str:
    """The same targets as a table: the header comments (and ``gait``), then
    ``time_s`` and the 12 outputs [rad], one row per motion frame."""
    buf = io.StringIO()
    for line in _header(motion, comments, gait):
        buf.write(line + "\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["time_s", *OUTPUTS])
    for i, row in enumerate(motion.frames):
        w.writerow([f"{i * FRAME:.3f}", *(f"{v:.9g}" for v in row)])
    return buf.getvalue()


# -- reading ---------------------------------------------------------------


def _where(path: Path | str, line: int, col: int) -> str:
    return f"{path}:{line}:{col}"


def _output_index(name: str, start: int) -> int | None:
    """Tekkotsu's ``getOutputIndex``: the first output from ``start`` on (then from
    the top) whose name begins with ``name`` less its trailing ``~``."""
    stem = name.rstrip("~")
    if not stem:
        return None
    n = len(ALL_OUTPUTS)
    for k in [*range(start, n), *range(0, start)]:
        if ALL_OUTPUTS[k].startswith(stem):
            return k
    return None


GAIT_PREFIX = "# gait.toml: "
"""The header lines that carry the exported gait, one TOML line each."""


def _meta(line: str, meta: dict[str, str]) -> None:
    if line.startswith(GAIT_PREFIX):
        meta["gait_toml"] = meta.get("gait_toml", "") + line[len(GAIT_PREFIX):] + "\n"
        return
    body = line[1:].strip()
    if body.startswith("zmpgait:"):
        key, _, value = body[len("zmpgait:"):].strip().partition(" ")
        if key:
            meta[key] = value.strip()


def embedded_gait(motion: Motion) -> GaitParams | None:
    """The gait a file's header carries (:data:`GAIT_PREFIX` lines), or None.

    Raises:
        ParameterError: the lines are not a gait.
    """
    text = motion.meta.get("gait_toml")
    if not text:
        return None
    import tomllib

    from zmpgait.gait.params import gait_from_dict

    try:
        return gait_from_dict(tomllib.loads(text))
    except (tomllib.TOMLDecodeError, ParameterError) as exc:
        raise ParameterError(f"the motion file's gait ('{GAIT_PREFIX.strip()}' lines): "
                             f"{exc}") from None


def read_tekkotsu(text: str, path: Path | str = "<motion>") -> Motion:
    """A MotionSequence as Tekkotsu reads it (module doc), sampled at every
    motion frame from time 0 to its last keyframe: each leg output linear
    between its keyframes and held before its first and after its last.

    Raises:
        ParameterError: not a MotionSequence, or a line it cannot read: the
            file, line and column, and what is allowed.
    """
    lines = text.splitlines()
    if not lines or not lines[0].startswith("#MSq"):
        raise ParameterError(f"{_where(path, 1, 1)}: a MotionSequence starts with '#MSq'")
    scale, now, last_idx = 1.0, 0, -1
    keys: dict[int, dict[int, float]] = {k: {} for k in range(12)}
    meta: dict[str, str] = {}
    ignored: list[str] = []
    ended = False
    for ln, raw in enumerate(lines[1:], start=2):
        line = raw.rstrip("\r")
        if not line.strip():
            continue
        if line.startswith("#"):
            if line.startswith("#END"):
                ended = True
                break
            _meta(line, meta)
            continue
        found = list(re.finditer(r"\S+", line))
        words = [m.group() for m in found]
        col = [m.start() + 1 for m in found]
        cmd = words[0]
        low = cmd.lower()
        here = (path, ln, line, words, col)
        if low in ("delay", "advancetime"):
            step = _integer(here, 1, "a whole number of milliseconds")
            if step < 0:
                raise ParameterError(f"{_where(path, ln, col[1])}: {cmd} {step}; allowed: "
                                     "a delay of 0 ms or more")
            now += step
        elif low == "settime":
            t = _integer(here, 1, "a time in whole milliseconds")
            if t < 0:
                raise ParameterError(f"{_where(path, ln, col[1])}: setTime {t}; allowed: 0 ms "
                                     "or later")
            now = t
        elif low == "radians":
            scale = 1.0
        elif low == "degrees":
            scale = math.pi / 180
        elif low in ("load", "overlay", "loadexplicit"):
            raise ParameterError(f"{_where(path, ln, col[0])}: {cmd} reads another file; "
                                 "allowed here: a self-contained MotionSequence (inline the "
                                 "posture or the motion it loads)")
        else:
            idx = _output_index(cmd, last_idx + 1)
            pair: tuple[int, ...] | None = None
            if idx is None:  # Tekkotsu's left-right pair: "Fr:rotor" sets LFr and RFr
                li = _output_index("L" + cmd, last_idx + 1)
                ri = None if li is None else _output_index("R" + cmd, li + 1)
                if li is not None and ri is not None:
                    pair = (li, ri)
            else:
                pair = (idx,)
            if pair is None:
                raise ParameterError(
                    f"{_where(path, ln, col[0])}: {cmd!r} is no ERS-7 output; allowed: "
                    "delay, advanceTime, setTime, radians, degrees, or an output name "
                    "(LFr:rotor, LFr:elvtr, LFr:knee, ... RBk:knee; NECK:tilt, TAIL:pan, "
                    "LED:..., optionally with a trailing ~)")
            if len(words) < 2:
                raise ParameterError(f"{_where(path, ln, len(line) + 1)}: {cmd} needs a value")
            try:
                value = float(words[1])
                weight = float(words[2]) if len(words) > 2 else 1.0
            except ValueError:
                bad = 1 if not _is_number(words[1]) else 2
                raise ParameterError(f"{_where(path, ln, col[bad])}: {words[bad]!r}; allowed: "
                                     "a number (the value, then an optional weight)") from None
            if not (math.isfinite(value) and math.isfinite(weight)) or weight < 0:
                raise ParameterError(f"{_where(path, ln, col[1])}: {cmd} {words[1]} "
                                     f"{words[2] if len(words) > 2 else ''}".rstrip()
                                     + "; allowed: a finite value and a weight of 0 or more")
            for k in pair:
                if k >= 12:
                    if ALL_OUTPUTS[k] not in ignored:
                        ignored.append(ALL_OUTPUTS[k])
                elif weight > 0:  # weight 0: the output is left as it is
                    keys[k][now] = value * scale
            last_idx = pair[-1]
    if not ended:
        raise ParameterError(f"{_where(path, len(lines) + 1, 1)}: no '#END' line; a "
                             "MotionSequence ends with one")
    missing = [OUTPUTS[k] for k in range(12) if not keys[k]]
    if missing:
        raise ParameterError(f"{path}: no keyframe for {', '.join(missing)}; allowed: a motion "
                             "that sets every leg output at least once")
    end = max(max(k) for k in keys.values())
    t = np.arange(end // FRAME_MS + 1) * FRAME_MS
    frames = np.empty((len(t), 12))
    for k in range(12):
        times = np.array(sorted(keys[k]), float)
        frames[:, k] = np.interp(t, times, [keys[k][int(x)] for x in times])
    return Motion(frames, meta, tuple(ignored))


def _integer(here: tuple, k: int, what: str) -> int:
    """Word ``k`` of a MotionSequence line as an integer (C's strtol base 0)."""
    path, ln, line, words, col = here
    if len(words) <= k:
        raise ParameterError(f"{_where(path, ln, len(line) + 1)}: {words[0]} needs {what}")
    try:
        return int(words[k], 0)
    except ValueError:
        raise ParameterError(f"{_where(path, ln, col[k])}: {words[0]} {words[k]!r}; "
                             f"allowed: {what}") from None


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def read_csv_motion(text: str, path: Path | str = "<motion>") -> Motion:
    """The table of :func:`write_csv`: ``#`` comment lines (``# zmpgait:`` ones
    kept), a header ``time_s`` and the 12 outputs (any order), a row per motion
    frame, 8 ms apart from 0.

    Raises:
        ParameterError: another header, a missing or extra column, a value that
            is not a number, or a time off the 8 ms grid: the line and column.
    """
    meta: dict[str, str] = {}
    body = []
    first = None
    for ln, line in enumerate(text.splitlines(), start=1):
        if line.startswith("#"):
            _meta(line, meta)
        elif line.strip():
            body.append((ln, line))
            first = first or ln
    if not body:
        raise ParameterError(f"{path}: no table; allowed: a header 'time_s,LFr:rotor,...' and "
                             "a row per 8 ms frame")
    rows = list(csv.reader([line for _, line in body]))
    header = [h.strip() for h in rows[0]]
    want = ["time_s", *OUTPUTS]
    if sorted(header) != sorted(want):
        raise ParameterError(f"{_where(path, body[0][0], 1)}: columns {header}; allowed: "
                             f"time_s and the 12 leg outputs {', '.join(OUTPUTS)}")
    order = [header.index(name) for name in want]
    frames = np.empty((len(rows) - 1, 12))
    for i, (row, (ln, _line)) in enumerate(zip(rows[1:], body[1:], strict=True)):
        if len(row) != len(want):
            raise ParameterError(f"{_where(path, ln, 1)}: {len(row)} values; allowed: "
                                 f"{len(want)} (time_s and 12 outputs)")
        vals = []
        for j in order:
            try:
                v = float(row[j])
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                col = 1 + sum(len(c) + 1 for c in row[:j])
                raise ParameterError(f"{_where(path, ln, col)}: {row[j]!r}; allowed: a "
                                     "finite number")
            vals.append(v)
        if abs(vals[0] - i * FRAME) > 1e-4:
            raise ParameterError(f"{_where(path, ln, 1)}: time_s {row[order[0]]}; allowed: "
                                 f"{i * FRAME:.3f} (a row every {FRAME_MS} ms from 0)")
        frames[i] = vals[1:]
    return Motion(frames, meta)


def read_motion(path: str | Path) -> Motion:
    """A MotionSequence (a file that starts with ``#MSq``) or a CSV table of
    targets, as :func:`write_tekkotsu` and :func:`write_csv` write them.

    Raises:
        ParameterError: unreadable, or not one of the two: the message names
            the file, the line and the column.
    """
    from zmpgait.io.readers import read_text

    path = Path(path)
    text = read_text(path, "motion file", 64 * 2 ** 20,
                     expected="a Tekkotsu MotionSequence (#MSq) or a CSV of joint targets")
    if text.startswith("#MSq"):
        return read_tekkotsu(text, path)
    return read_csv_motion(text, path)


