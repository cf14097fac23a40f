"""One hardened reader per kind of file the project reads.

Every file a user hands the project (a gait, a config, a trace, a calibration)
and every file of a run folder (its config, checkpoint, logs and summary) is
read through this module:

- only a regular file is opened: a FIFO, a device, a socket or a folder is
  refused before anything can block on it (the path is checked with ``stat``,
  opened with ``O_NONBLOCK`` and checked again on the open descriptor);
- at most a size cap per kind is read (below; generous, far above what the
  project writes), so that a stray multi-GB file is refused, not loaded;
- the bytes are decoded and parsed with their shape checked (a JSON object
  where one is expected, a log line that is an object, an array of the
  expected number of dimensions and a plain numeric type whose header agrees
  with its size before anything is allocated);
- every way it can fail is one line naming the file and what is wrong: a
  :class:`~zmpgait.errors.ParameterError`, or the error class the caller
  names (a run folder's :class:`~zmpgait.evolution.runfolder.RunFolderError`);
- a file of a folder the project reads (a run, walk or experiment folder:
  ``follow=False``) is read only as the folder's own: a symbolic link there is
  refused, never followed out of the folder (checked with ``lstat`` and opened
  with ``O_NOFOLLOW``);
- what is read is checked where it is used: :func:`check_fields` checks the
  fields a reader indexes (their presence and JSON kind) against a spec, and
  says which field of which file is wrong.

:func:`os_error_text` words an :class:`OSError` as one line naming its file
(``cannot write F: No space left on device (ENOSPC)`` where Python's own
text is ``[Errno 28] No space left on device: 'F'``).

Size caps (generous: far above what the project writes):

- :data:`TOML_MAX` 1 MiB: gait and config files (a few kB);
- :data:`JSON_MAX` 256 MiB: a checkpoint (a population of 10 000 is a few MB),
  a summary, a calibration file;
- :data:`LOG_MAX` 64 GiB: a JSON-lines log (read one line at a time), each
  line at most :data:`LINE_MAX` 16 MiB (a record is about 1 kB);
- :data:`TRACE_MAX` 1 GiB: a trace ``.npz`` and the arrays it holds (a
  10-minute trial holds about 60 MB);
- :data:`MEDIA_MAX` 256 MiB: a figure or a video a page embeds (a run's
  video is a few MB).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import stat
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

from zmpgait.errors import ParameterError, ZmpgaitError

KiB, MiB, GiB = 1 << 10, 1 << 20, 1 << 30
TOML_MAX = 1 * MiB
"""Largest gait or config TOML file read [bytes]."""
JSON_MAX = 256 * MiB
"""Largest JSON file (checkpoint, summary, calibration) read [bytes]."""
LOG_MAX = 64 * GiB
"""Largest JSON-lines log read [bytes] (it is read one line at a time)."""
LINE_MAX = 16 * MiB
"""Longest line of a JSON-lines log read [bytes]."""
TRACE_MAX = 1 * GiB
"""Largest trace ``.npz`` read, and most bytes its arrays may hold [bytes]."""
MEDIA_MAX = 256 * MiB
"""Largest figure or video a page embeds [bytes]."""

ErrorType = type[ZmpgaitError]


def json_kind(obj: Any) -> str:
    """What a parsed JSON value is, in JSON's words (``an object``, ``an array`` ...)."""
    if obj is None:
        return "null"
    if isinstance(obj, bool):
        return "true or false"
    for kind, name in ((dict, "an object"), (list, "an array"), (str, "a string"),
                       (int | float, "a number")):
        if isinstance(obj, kind):
            return name
    return type(obj).__name__


def _one_line(text: str, width: int = 160) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= width else text[: width - 3] + "..."


def _file_kind(mode: int) -> str | None:
    """Why a file of this mode is not read (None: a regular file)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a folder"
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return f"is not a regular file ({name})"
    return "is not a regular file"


def _why(exc: OSError) -> str:
    return exc.strerror or _one_line(str(exc))


def link_refusal(path: str | Path, what: str, error: ErrorType = ParameterError) -> ZmpgaitError:
    """The one-line refusal of reading a folder's file ``path`` that is a symbolic link."""
    return error(f"{what} {path} is a symbolic link; zmpgait reads a folder's own files, "
                 "never a link out of it (copy the file in, if it is meant to be there)")


def own_file(path: str | Path, what: str, *, error: ErrorType = ParameterError) -> Path:
    """``path`` as a Path if it is a regular file of its folder (not a link, a FIFO,
    a device, a folder), for a loader that opens it by name afterwards.

    Raises:
        error: missing, a symbolic link, or not a regular file (one line naming it).
    """
    path = Path(path)
    _regular_stat(path, what, error, follow=False)
    return path


def _regular_stat(path: Path, what: str, error: ErrorType, follow: bool,
                  hint: str = "") -> None:
    """Raise ``error`` in one line where ``path`` is missing, unreadable or not a
    regular file (``follow`` False: the path itself is checked, a link refused)."""
    try:
        st = os.stat(path) if follow else os.lstat(path)
    except FileNotFoundError:
        raise error(f"{what} {path} does not exist") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        why = _why(exc) if isinstance(exc, OSError) else "not a usable path"
        raise error(f"{what} {path} cannot be read ({why})") from None
    if stat.S_ISLNK(st.st_mode):
        raise link_refusal(path, what, error)
    kind = _file_kind(st.st_mode)
    if kind:
        raise error(f"{what} {path} {kind}{hint}")


def is_own_file(path: str | Path) -> bool:
    """Whether ``path`` is a regular file of its folder (not a link): what a folder's
    reader reads (:func:`own_file`), for the ones that are optional."""
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except (OSError, ValueError):
        return False


@contextlib.contextmanager
def open_regular(path: str | Path, what: str, limit: int, *, expected: str = "",
                 error: ErrorType = ParameterError,
                 follow: bool = True) -> Iterator[tuple[IO[bytes], int]]:
    """Open a regular file of at most ``limit`` bytes for reading: ``(file, size)``.

    Args:
        path: the file.
        what: what it is, for messages ("gait file", "trace").
        limit: the size cap [bytes].
        expected: what a good one is, added to a refusal ("a TOML file").
        error: the error class raised.
        follow: False for a file of a folder the project reads (a run's): a
            symbolic link is refused (:func:`link_refusal`), never followed.

    Raises:
        error: missing, unreadable, not a regular file (checked without
            blocking: a FIFO is refused, never waited on), larger than ``limit``,
            or (``follow=False``) a symbolic link.
    """
    path = Path(path)
    hint = f"; {expected} is expected" if expected else ""
    _regular_stat(path, what, error, follow, hint)  # before opening: a FIFO never blocks
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags if follow else flags | os.O_NOFOLLOW)
    except OSError as exc:
        if exc.errno == errno.ELOOP and not follow:  # made a link since the lstat
            raise link_refusal(path, what, error) from None
        raise error(f"{what} {path} cannot be read ({_why(exc)})") from None
    try:
        st = os.fstat(fd)  # the file opened: it may have been swapped since the stat
        kind = _file_kind(st.st_mode)
        if kind:
            raise error(f"{what} {path} {kind}{hint}")
        if st.st_size > limit:
            raise error(f"{what} {path} is {st.st_size} bytes; at most {limit} are read"
                        f"{hint or ''}")
        f = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    with f:
        yield f, st.st_size


def read_bytes(path: str | Path, what: str, limit: int, *, expected: str = "",
               error: ErrorType = ParameterError, follow: bool = True) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (:func:`open_regular`)."""
    with open_regular(path, what, limit, expected=expected, error=error,
                      follow=follow) as (f, _):
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise error(f"{what} {path} cannot be read ({_why(exc)})") from None
    if len(data) > limit:  # it grew while read
        raise error(f"{what} {path} is over {limit} bytes; at most {limit} are read")
    return data


def read_text(path: str | Path, what: str, limit: int, *, expected: str = "",
              error: ErrorType = ParameterError, follow: bool = True) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes."""
    data = read_bytes(path, what, limit, expected=expected, error=error, follow=follow)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        hint = f"; {expected} is expected" if expected else ""
        raise error(f"{what} {path} is not UTF-8 text (byte {exc.start}){hint}") from None


def parse_json(text: str | bytes, where: str, *, error: ErrorType = ParameterError) -> Any:
    """``json.loads`` with every failure one line starting with ``where``."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{where} is not JSON ({exc})") from None
    except RecursionError:
        raise error(f"{where} is nested too deeply to be a file of this project") from None
    except (ValueError, UnicodeDecodeError) as exc:  # an integer of > 4300 digits
        raise error(f"{where} is not JSON ({_one_line(str(exc), 100)})") from None


def read_json(path: str | Path, what: str, *, limit: int = JSON_MAX,
              kind: type | None = dict, expected: str = "",
              error: ErrorType = ParameterError, follow: bool = True) -> Any:
    """A JSON file, parsed; of type ``kind`` (default: an object) unless ``kind`` is None.

    Raises:
        error: unreadable (:func:`open_regular`), not UTF-8, not JSON, or not
            a ``kind``; the message names the file.
    """
    text = read_text(path, what, limit, expected=expected, error=error, follow=follow)
    obj = parse_json(text, f"{what} {path}", error=error)
    if kind is not None and not isinstance(obj, kind):
        want = expected or json_kind(kind())
        raise error(f"{what} {path} holds {json_kind(obj)}, not {want}")
    return obj


def iter_jsonl(path: str | Path, what: str, *, limit: int = LOG_MAX,
               line_limit: int = LINE_MAX, error: ErrorType = ParameterError,
               follow: bool = True) -> Iterator[tuple[int, dict[str, Any]]]:
    """The records of a JSON-lines log: ``(line number, object)`` for each line.

    A last line without its newline that is not JSON is a line cut by a
    kill: the log ends before it. Every other line must be a JSON object.

    Raises:
        error: unreadable, a line over ``line_limit`` bytes, a line that is
            not JSON or not an object (named by its number).
    """
    with open_regular(path, what, limit, expected="a JSON-lines log", error=error,
                      follow=follow) as (f, _):
        k = 0
        while True:
            try:
                raw = f.readline(line_limit + 1)
            except OSError as exc:
                raise error(f"{what} {path} cannot be read ({_why(exc)})") from None
            if not raw:
                return
            k += 1
            whole = raw.endswith(b"\n")
            if len(raw) > line_limit and not whole:
                raise error(f"{what} {path} line {k} is over {line_limit} bytes; a log "
                            "record is a line of a few kB")
            try:
                row = json.loads(raw.decode("utf-8"))
            except (ValueError, RecursionError) as exc:  # JSONDecodeError, UnicodeDecodeError
                if not whole:
                    return  # cut by a kill, past the last checkpoint
                why = ("nested too deeply" if isinstance(exc, RecursionError)
                       else "not UTF-8 text" if isinstance(exc, UnicodeDecodeError)
                       else "not JSON")
                raise error(f"{what} {path} line {k} is {why}") from None
            if not isinstance(row, dict):
                raise error(f"{what} {path} line {k} holds {json_kind(row)}, not a JSON "
                            "object (a log record)")
            yield k, row


def read_jsonl(path: str | Path, what: str, *, limit: int = LOG_MAX,
               error: ErrorType = ParameterError, follow: bool = True) -> list[dict[str, Any]]:
    """Every record of a JSON-lines log (:func:`iter_jsonl`), in order."""
    return [row for _, row in iter_jsonl(path, what, limit=limit, error=error, follow=follow)]


def _human(n: int) -> str:
    for unit, size in (("TiB", 1 << 40), ("GiB", GiB), ("MiB", MiB), ("KiB", KiB)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n} bytes"


def read_npz(path: str | Path, what: str, arrays: Mapping[str, int], *,
             limit: int = TRACE_MAX, expected: str = "a .npz file",
             error: ErrorType = ParameterError, follow: bool = True) -> dict[str, Any]:
    """The arrays ``arrays`` (name -> number of dimensions) of a ``.npz`` file,
    as float64 arrays; others in the file are not read.

    Each array's ``.npy`` header is read first: its type must be a plain
    number (boolean, integer or float: no record, object or text type), its
    number of dimensions the one asked for, and the bytes its shape claims
    those the file holds, at most ``limit`` in all (as float64), before anything is
    allocated (a header claiming 10¹² rows is refused, not allocated). No
    pickled object is ever loaded.

    Raises:
        error: unreadable, not a zip archive, an array missing or not as
            above; the message names the file and the array.
    """
    import zipfile

    import numpy as np
    from numpy.lib import format as npy

    path = Path(path)
    where = f"{what} {path}"
    out: dict[str, Any] = {}
    budget = limit
    with open_regular(path, what, limit, expected=expected, error=error,
                      follow=follow) as (f, _):
        try:
            z = zipfile.ZipFile(f)
        except Exception as exc:  # zipfile raises a zoo on a damaged file
            raise error(f"{where} is not a readable .npz (zip) file "
                        f"({_one_line(str(exc) or type(exc).__name__, 80)}); "
                        f"{expected} is expected") from None
        with z:
            names = set(z.namelist())
            missing = [n for n in arrays if f"{n}.npy" not in names]
            if missing:
                raise error(f"{where} has no {' or '.join(missing)} array; {expected} "
                            f"holding {', '.join(arrays)} is expected")
            for name, ndim in arrays.items():
                info = z.getinfo(f"{name}.npy")
                try:
                    with z.open(info) as m:
                        version = npy.read_magic(m)
                        if version == (1, 0):
                            shape, fortran, dtype = npy.read_array_header_1_0(m)
                        elif version in ((2, 0), (3, 0)):
                            shape, fortran, dtype = npy.read_array_header_2_0(m)
                        else:
                            raise ValueError(f"unknown .npy version {version}")
                        header = m.tell()
                        if (dtype.fields is not None or dtype.subdtype is not None
                                or dtype.kind not in "biuf" or dtype.hasobject):
                            raise error(f"{where}: array {name} holds {dtype} values; a "
                                        "plain number type (float, integer, boolean) is "
                                        "expected")
                        if len(shape) != ndim:
                            raise error(f"{where}: array {name} has shape {shape}; "
                                        f"{ndim} dimension{'s' * (ndim != 1)} expected")
                        if any(int(s) < 0 for s in shape):
                            raise error(f"{where}: array {name} has shape {shape}: a "
                                        "negative size; the file is damaged")
                        count = 1
                        for s in shape:
                            count *= int(s)
                        nbytes = count * dtype.itemsize
                        held = info.file_size - header
                        if nbytes != held:
                            raise error(f"{where}: array {name} claims shape {shape} of "
                                        f"{dtype} ({_human(nbytes)}) but holds "
                                        f"{_human(max(held, 0))}: the file is damaged")
                        loaded = max(nbytes, count * 8)  # read, then as float64
                        if loaded > budget:
                            raise error(f"{where}: its arrays hold over {limit} bytes (as "
                                        f"float64); at most {limit} are read")
                        budget -= loaded
                        data = m.read(nbytes)
                except ZmpgaitError:
                    raise
                except Exception as exc:  # zlib, zipfile, numpy's header parser
                    raise error(f"{where}: array {name} cannot be read "
                                f"({_one_line(str(exc) or type(exc).__name__, 80)}); "
                                f"{expected} is expected") from None
                if len(data) != nbytes:
                    raise error(f"{where}: array {name} is cut short ({len(data)} of {nbytes} "
                                "bytes)")
                arr = np.frombuffer(data, dtype=dtype).reshape(shape,
                                                               order="F" if fortran else "C")
                out[name] = arr.astype(np.float64)
    return out


class Number:
    """:func:`check_fields`' spec of a JSON number (an int or a float, not true/false)."""


def _spec_words(spec: Any) -> str:
    if spec is Number:
        return "a number"
    if isinstance(spec, dict):
        return "an object"
    if isinstance(spec, list):
        return "an array"
    return {str: "a string", bool: "true or false", int: "an integer"}.get(spec, str(spec))


def check_fields(obj: Any, spec: Any, where: str, *, path: str = "",
                 error: ErrorType = ParameterError) -> Any:
    """``obj`` (parsed JSON) if it has the fields ``spec`` names, of their kinds; a
    reader checks with it what it indexes before it indexes it.

    ``spec`` is :class:`Number`, ``str``, ``bool``, ``int`` (a value of that kind);
    ``None`` (anything); ``{"key": spec, "key?": spec}`` (an object with those
    fields, ``?``: absent or null allowed; other fields allowed); ``{str: spec}``
    (an object whose every value is ``spec``); ``[spec]`` or ``[spec, n]`` (an
    array, at least ``n`` long, of ``spec`` s).

    Raises:
        error: ``{where}: field genomes.zmp.runs[0].best_fitness is a string, not a
            number`` (or ``has no field ...``); the first field found wrong.
    """
    name = path or "the top level"

    def wrong(want: str) -> ZmpgaitError:
        return error(f"{where}: {'field ' + path if path else 'it'} is {json_kind(obj)}, "
                     f"not {want}")

    if spec is None:
        return obj
    if spec is Number:
        if isinstance(obj, bool) or not isinstance(obj, int | float):
            raise wrong("a number")
    elif isinstance(spec, type):
        if not isinstance(obj, spec) or (spec is int and isinstance(obj, bool)):
            raise wrong(_spec_words(spec))
    elif isinstance(spec, list):
        if not isinstance(obj, list):
            raise wrong("an array")
        if len(spec) > 1 and len(obj) < spec[1]:
            raise error(f"{where}: field {name} holds {len(obj)} values, not at least "
                        f"{spec[1]}")
        for i, v in enumerate(obj):
            check_fields(v, spec[0], where, path=f"{path}[{i}]", error=error)
    elif isinstance(spec, dict):
        if not isinstance(obj, dict):
            raise wrong("an object")
        if str in spec:
            for k, v in obj.items():
                check_fields(v, spec[str], where, path=f"{path}.{k}" if path else str(k),
                             error=error)
            return obj
        for key, sub in spec.items():
            optional = key.endswith("?")
            key = key.rstrip("?")
            full = f"{path}.{key}" if path else key
            if key not in obj or (optional and obj[key] is None):
                if optional:
                    continue
                raise error(f"{where}: it has no field {full} ({_spec_words(sub)} expected)")
            check_fields(obj[key], sub, where, path=full, error=error)
    else:  # pragma: no cover - a spec of this module's callers
        raise TypeError(f"check_fields: unknown spec {spec!r}")
    return obj


def os_error_text(exc: OSError, path: str | Path | None = None,
                  action: str | None = None) -> str:
    """One line for an :class:`OSError`: the file, what was done and why.

    ``cannot write runs/a/checkpoint.json: No space left on device (ENOSPC)``
    (with ``action="write"``), or ``runs/a/checkpoint.json: No space left on
    device (ENOSPC)``; the file is ``path``, else the error's own (both of a
    rename), else left out.
    """
    name = path if path is not None else exc.filename
    why = exc.strerror or _one_line(str(exc), 100)
    code = errno.errorcode.get(exc.errno) if isinstance(exc.errno, int) else None
    tail = f" ({code})" if code else ""
    if name is None:
        return f"{why}{tail}"
    target = f"{name} -> {exc.filename2}" if exc.filename2 is not None else f"{name}"
    return f"{'cannot ' + action + ' ' if action else ''}{target}: {why}{tail}"

