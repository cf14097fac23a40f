"""Writes that harm nothing else on the disk.

Every file the project writes is one it creates itself: the new content goes
to a temporary file made beside the target with ``O_CREAT | O_EXCL |
O_NOFOLLOW`` under an unpredictable name (``.NAME.<random>.tmp``), is
flushed to disk, then renamed over the target (:func:`os.replace` replaces
a name, it never follows a link there). A target that is a symbolic link is
refused (:class:`UnsafeWrite`: "``PATH`` is a symbolic link; zmpgait does not
write through links"), so neither the file a link points to nor the user's
link is touched. Appends (:func:`append`) and truncations (:func:`truncate`)
open the file with ``O_NOFOLLOW`` and work on regular files only.

An output folder is the command's own: :func:`claim_folder` lets a command
write into a folder only if it is absent, empty, or holds the marker file
that command wrote there (``.zmpgait-<kind>``: ``.zmpgait-walk``,
``.zmpgait-report``, ``.zmpgait-run`` ...); a folder holding anything else
is refused with the fix, and neither ``/`` nor the home folder itself is ever
an output folder.

What the project sets aside to put back later (the run that ``evolve
--force`` replaces) goes into a folder it makes (:func:`set_aside_folder`)
with a marker file in it; :func:`remove_set_aside` deletes such a folder only
when the marker is there and deletes nothing but the names it was given: a
folder the project did not make is never deleted.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import os
import secrets
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from zmpgait.errors import ZmpgaitError

SET_ASIDE_PREFIX = ".zmpgait-set-aside-"
"""Name prefix of the folders :func:`set_aside_folder` makes."""
SET_ASIDE_MARKER = "ZMPGAIT_SET_ASIDE"
"""The marker file in such a folder; its first line is :data:`SET_ASIDE_TEXT`."""
SET_ASIDE_TEXT = "zmpgait set-aside folder: files a run replaced, kept until the new run's " \
                 "first checkpoint"
_MARKER_MAX_BYTES = 4096


class UnsafeWrite(ZmpgaitError, OSError):
    """A file the project would write is a symbolic link, a folder or not a
    regular file (or its folder is a link to nothing); nothing was written."""


def link_refusal(path: str | Path) -> UnsafeWrite:
    """The one-line refusal of writing through the link ``path``."""
    return UnsafeWrite(f"{path} is a symbolic link; zmpgait does not write through links")


def check_target(path: str | Path) -> Path:
    """``path`` as a Path if a file can be written there: nothing, or a regular file.

    Raises:
        UnsafeWrite: ``path`` is a symbolic link, a folder or another kind of file.
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return path
    except OSError:  # e.g. a parent that is not a folder: the write says why
        return path
    if stat.S_ISLNK(st.st_mode):
        raise link_refusal(path)
    if stat.S_ISDIR(st.st_mode):
        raise UnsafeWrite(f"{path} is a folder; zmpgait writes a file there: move it away "
                          "first")
    if not stat.S_ISREG(st.st_mode):
        raise UnsafeWrite(f"{path} is not a regular file (a FIFO, socket or device); "
                          "zmpgait writes a file there: move it away first")
    return path


def check_targets(folder: str | Path, names: Iterable[str]) -> None:
    """:func:`check_target` for each of ``names`` in ``folder``, before any is written."""
    for name in names:
        check_target(Path(folder) / name)


def make_folder(path: str | Path) -> Path:
    """Make the folder ``path`` (and its parents) if it is not there; return it.

    A link to a folder is a folder (the user put the outputs elsewhere); the
    files written into it are checked one by one.

    Raises:
        UnsafeWrite: ``path`` is a link to nothing or to a file.
        OSError: it cannot be made (the message names it).
    """
    path = Path(path)
    if os.path.islink(path) and not path.is_dir():
        raise UnsafeWrite(f"{path} is a symbolic link to {os.readlink(path)!r}, not to a "
                          "folder; zmpgait does not write through links")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise UnsafeWrite(f"{path} exists and is not a folder; an output folder is "
                          "expected") from None
    return path


def _temp(path: Path, suffix: str = ".tmp") -> tuple[int, Path]:
    """A new file beside ``path`` that no one else has: ``(fd, its path)``."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}{suffix}")
        try:
            return os.open(tmp, flags, 0o666), tmp  # the umask applies, as open(..., "w")
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no unused temporary name", str(path))


def temp_beside(path: str | Path, suffix: str = ".tmp") -> Path:
    """A new empty file beside ``path`` (``O_EXCL | O_NOFOLLOW``, an unpredictable
    name ending in ``suffix``) for a writer that needs a name (an encoder); the
    caller renames it over ``path`` (:func:`replace`) or removes it."""
    fd, tmp = _temp(check_target(path), suffix)
    os.close(fd)
    return tmp


def replace(tmp: str | Path, path: str | Path) -> None:
    """Rename the file ``tmp`` over ``path``, refusing a link or a folder there."""
    check_target(path)
    os.replace(tmp, path)


def _named(exc: OSError, path: Path) -> OSError:
    """``exc`` naming ``path``, not its temporary file (a full disk says which file
    it could not write)."""
    if exc.errno is None or isinstance(exc, ZmpgaitError):
        return exc
    return type(exc)(exc.errno, exc.strerror or str(exc), str(path))


@contextlib.contextmanager
def atomic_file(path: str | Path, mode: str = "wb", **open_kw: Any) -> Iterator[IO[Any]]:
    """A new file object whose content replaces ``path`` when the block ends
    without an error (flushed and fsync'ed first); on an error ``path`` is as it
    was and the temporary file is gone.

    Raises:
        UnsafeWrite: ``path`` is a link, a folder or not a regular file.
        OSError: the folder cannot be written (the message names the file).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_file writes a new file: mode 'w' or 'wb', not {mode!r}")
    path = check_target(path)
    if "b" not in mode:
        open_kw.setdefault("encoding", "utf-8")
    try:
        fd, tmp = _temp(path)
    except OSError as exc:
        raise _named(exc, path) from None
    try:
        with os.fdopen(fd, mode, **open_kw) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise _named(exc, path) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_with(path: str | Path, writer: Any, /, *args: Any, **kw: Any) -> Path:
    """``writer(file, *args, **kw)`` into ``path`` atomically (:func:`atomic_file`,
    binary): ``write_with(p, np.savez, x=x)``."""
    with atomic_file(path, "wb") as f:
        writer(f, *args, **kw)
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_file`); return the path."""
    with atomic_file(path, "wb") as f:
        f.write(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_file`); return the path."""
    return write_bytes(path, text.encode("utf-8"))


def copy_file(src: str | Path, dst: str | Path) -> Path:
    """Copy the file ``src`` to ``dst`` atomically (:func:`atomic_file`)."""
    import shutil

    with open(src, "rb") as s, atomic_file(dst, "wb") as d:
        shutil.copyfileobj(s, d)
    return Path(dst)


def save_figure(fig: Any, path: str | Path, **savefig_kw: Any) -> Path:
    """``fig.savefig`` (matplotlib) into ``path`` atomically, its format from the suffix."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    with atomic_file(path, "wb") as f:
        fig.savefig(f, format=fmt, **savefig_kw)
    return path


def _open_existing(path: Path, flags: int) -> int:
    """An fd of the regular file ``path``, opened without following a link."""
    try:
        fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise link_refusal(path) from None
        if exc.errno == errno.ENXIO:  # a FIFO no one reads
            raise UnsafeWrite(f"{path} is not a regular file (a FIFO); zmpgait writes "
                              "only regular files") from None
        raise _named(exc, path) from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise UnsafeWrite(f"{path} is not a regular file; zmpgait writes only regular files")
    return fd


def append(path: str | Path, data: bytes) -> int:
    """Append ``data`` to the existing regular file ``path`` (never through a
    link), fsync'ed; return the file's size after it [bytes]."""
    path = Path(path)
    fd = _open_existing(path, os.O_WRONLY | os.O_APPEND)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
        return os.fstat(fd).st_size
    except OSError as exc:
        raise _named(exc, path) from None
    finally:
        os.close(fd)


def truncate(path: str | Path, size: int) -> None:
    """Cut the existing regular file ``path`` (never through a link) to ``size`` bytes."""
    path = Path(path)
    fd = _open_existing(path, os.O_WRONLY)
    try:
        os.ftruncate(fd, size)
        os.fsync(fd)
    except OSError as exc:
        raise _named(exc, path) from None
    finally:
        os.close(fd)


MARKER_PREFIX = ".zmpgait-"
"""Name prefix of the marker files (``.zmpgait-walk``) that make a folder a command's own."""


def _marker_bytes(path: Path) -> bytes | None:
    """The first bytes of a marker file: read only if it is a regular file (not a
    link, never blocking on a FIFO); None where it is not one or cannot be read."""
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return None
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
        try:
            return os.read(fd, _MARKER_MAX_BYTES)
        finally:
            os.close(fd)
    except OSError:
        return None


def marker_path(folder: str | Path, kind: str) -> Path:
    """The marker file of a ``kind`` folder (``folder/.zmpgait-<kind>``)."""
    return Path(folder) / f"{MARKER_PREFIX}{kind}"


def _marker_head(kind: str) -> bytes:
    return f"zmpgait {kind} folder:".encode()


def has_marker(folder: str | Path, kind: str) -> bool:
    """Whether ``folder`` holds the marker of a ``kind`` folder (a regular file, not a
    link, whose first line :func:`write_marker` wrote)."""
    head = _marker_bytes(marker_path(folder, kind))
    return head is not None and head.startswith(_marker_head(kind))


def write_marker(folder: str | Path, kind: str) -> Path:
    """Write the marker that makes ``folder`` a ``kind`` folder of zmpgait's."""
    from zmpgait import __version__

    return write_text(marker_path(folder, kind),
                      f"zmpgait {kind} folder: its files are outputs of zmpgait "
                      f"(written by zmpgait {__version__}); zmpgait writes into it again, "
                      "and into no other folder that holds files\n")


def refuse_root_or_home(folder: Path, what: str, kind: str) -> None:
    """Refuse ``/`` and the home folder itself as an output folder."""
    try:
        here = folder.resolve()
        special = {Path("/").resolve(): "the root folder /",
                   Path.home().resolve(): "the home folder"}
    except (OSError, RuntimeError):
        return
    if here in special:
        raise UnsafeWrite(f"{what} {folder} is {special[here]}; zmpgait writes its outputs "
                          f"into a folder of their own: give one, e.g. {what} "
                          f"{folder / ('zmpgait-' + kind)}")


def check_folder(folder: str | Path, kind: str, *, names: Iterable[str] = (),
                 required: Iterable[str] = (), force: bool = False, what: str = "--out",
                 fix: str = "", older: Callable[[Path], bool] | None = None) -> Path:
    """Whether a command may write its ``kind`` outputs into ``folder``; nothing is
    written (:func:`claim_folder` checks with it, then makes the folder its own).

    It may if ``folder`` is absent or empty, or holds the ``kind`` marker
    (:func:`has_marker`: the command wrote there before). With ``force`` it also
    may where every entry matches one of ``names`` (glob patterns) and the
    ``required`` ones are all there: what an older zmpgait, which wrote no marker,
    left there; and where ``older(folder)`` says an older zmpgait made it (its record
    file, written with zmpgait's provenance, is there). Anything else is refused.

    Raises:
        UnsafeWrite: ``/`` or the home folder; a folder holding other files (they
            are named, with the fix: ``fix`` or ``--force`` where only the command's
            own names are there); ``folder`` is a file.
    """
    folder = Path(folder)
    refuse_root_or_home(folder, what, kind)
    if os.path.lexists(folder) and not folder.is_dir():
        raise UnsafeWrite(f"{what} {folder} is a file; a folder is expected")
    if folder.is_dir() and not has_marker(folder, kind) \
            and not (older is not None and older(folder)):
        held = sorted(p.name for p in folder.iterdir())
        pats = tuple(names)
        others = [n for n in held if not any(fnmatch.fnmatchcase(n, p) for p in pats)]
        lacking = [n for n in required if n not in held]
        if held and (others or lacking or not force):
            listed = others or held
            shown = ", ".join(listed[:3]) + (" ..." if len(listed) > 3 else "")
            older = ("" if others or lacking else
                     f"; if an older zmpgait wrote them, {fix or '--force'} replaces them")
            raise UnsafeWrite(
                f"{what} {folder} holds files that are not a zmpgait {kind}'s ({shown}; no "
                f"{MARKER_PREFIX}{kind} marker){older}; give a new or empty folder "
                "(nothing was written)")
    return folder


def claim_folder(folder: str | Path, kind: str, *, names: Iterable[str] = (),
                 required: Iterable[str] = (), force: bool = False, what: str = "--out",
                 fix: str = "", older: Callable[[Path], bool] | None = None) -> Path:
    """Make ``folder`` a ``kind`` output folder of the command's own (made where
    absent, its marker written) if :func:`check_folder` allows it; return it."""
    folder = check_folder(folder, kind, names=names, required=required, force=force,
                          what=what, fix=fix, older=older)
    make_folder(folder)
    if not has_marker(folder, kind):
        write_marker(folder, kind)
    return folder


def set_aside_folder(folder: str | Path) -> Path:
    """A new folder in ``folder`` (``.zmpgait-set-aside-<random>``, mode 0700) with
    its marker file, to move files into until they go for good or come back."""
    d = Path(tempfile.mkdtemp(prefix=SET_ASIDE_PREFIX, dir=folder))
    write_text(d / SET_ASIDE_MARKER, f"{SET_ASIDE_TEXT}\npid {os.getpid()}\n")
    return d


def is_set_aside(d: str | Path) -> bool:
    """Whether ``d`` is a folder :func:`set_aside_folder` made (its marker is there)."""
    d = Path(d)
    if not d.name.startswith(SET_ASIDE_PREFIX):
        return False
    try:
        if not stat.S_ISDIR(os.lstat(d).st_mode):
            return False
    except OSError:
        return False
    head = _marker_bytes(d / SET_ASIDE_MARKER)
    return head is not None and head.split(b"\n", 1)[0] == SET_ASIDE_TEXT.encode()


def remove_set_aside(d: str | Path, names: Iterable[str]) -> bool:
    """Delete the set-aside folder ``d``: its entries among ``names`` (files or
    links, never folders), its marker, then the folder if nothing else is in it.

    A folder without the marker (:func:`is_set_aside`) is left as it is. Returns
    whether the folder is gone.
    """
    d = Path(d)
    if not is_set_aside(d):
        return False
    allowed = set(names)
    for p in d.iterdir():
        if p.name in allowed and not stat.S_ISDIR(os.lstat(p).st_mode):
            p.unlink()
    try:
        left = [p.name for p in d.iterdir() if p.name != SET_ASIDE_MARKER]
        if left:
            return False
        (d / SET_ASIDE_MARKER).unlink()
        d.rmdir()
    except OSError:
        return False
    return True


__all__ = ["MARKER_PREFIX", "SET_ASIDE_MARKER", "SET_ASIDE_PREFIX", "UnsafeWrite", "append",
           "atomic_file", "check_folder", "check_target", "check_targets", "claim_folder",
           "copy_file", "has_marker", "is_set_aside", "link_refusal", "make_folder",
           "marker_path", "refuse_root_or_home", "remove_set_aside", "replace", "save_figure",
           "set_aside_folder", "temp_beside", "truncate", "write_bytes", "write_marker",
           "write_text", "write_with"]
