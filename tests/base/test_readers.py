"""The hardened readers: only regular files, never a hang (real FIFOs), size
caps, shapes checked before anything is allocated, and any byte string either
read or refused on one line naming the file (property tests)."""

import errno
import io
import json
import os
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zmpgait.errors import ParameterError
from zmpgait.io.readers import (
    iter_jsonl,
    os_error_text,
    read_json,
    read_jsonl,
    read_npz,
    read_text,
)
from zmpgait.io.tomlio import read_toml

TRACE = {"t": 1, "qpos": 2}
PROPERTY = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def within(fn, path: Path, seconds: float = 10.0):
    """``fn()`` run on a thread; a FIFO at ``path`` still waited on after
    ``seconds`` is opened for writing to free it, and the test fails."""
    out: dict = {}

    def run():
        try:
            out["value"] = fn()
        except BaseException as exc:  # handed to the test
            out["error"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    if t.is_alive():
        fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)  # the reader waits for a writer
        os.close(fd)
        t.join(5)
        pytest.fail(f"{fn} blocked on {path}")
    if "error" in out:
        raise out["error"]
    return out.get("value")


def refused(fn, path: Path, words: str = "") -> str:
    """The one-line ParameterError ``fn()`` raises, naming ``path`` (and ``words``)."""
    with pytest.raises(ParameterError) as exc:
        within(fn, path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg and words in msg, msg
    return msg


def _npz(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _one_npy(a) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def _npy_member(header: dict, data: bytes) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, header)
    return buf.getvalue() + data


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


READERS = {
    "text": lambda p: read_text(p, "file", 1 << 20),
    "json": lambda p: read_json(p, "summary"),
    "jsonl": lambda p: read_jsonl(p, "generation log"),
    "npz": lambda p: read_npz(p, "trace", TRACE),
    "toml": lambda p: read_toml(p, "gait file"),
}


@pytest.mark.parametrize("kind", sorted(READERS))
def test_fifos_devices_and_folders_are_refused_without_blocking(tmp_path, kind):
    read = READERS[kind]
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    refused(lambda: read(fifo), fifo, "is not a regular file (a FIFO)")
    refused(lambda: read(Path("/dev/zero")), Path("/dev/zero"), "character device")
    refused(lambda: read(tmp_path), tmp_path, "is a folder")
    refused(lambda: read(tmp_path / "none"), tmp_path / "none", "does not exist")
    loop = tmp_path / "loop"
    os.symlink(loop, loop)
    refused(lambda: read(loop), loop, "cannot be read")


def test_size_caps_are_checked_before_reading(tmp_path):
    big = tmp_path / "big.json"
    big.write_text("[" + " " * 5000 + "]")
    msg = refused(lambda: read_json(big, "summary", limit=4096, kind=None), big,
                  "at most 4096 are read")
    assert "5002 bytes" in msg
    good = tmp_path / "t.npz"
    good.write_bytes(_npz(t=np.arange(600.0), qpos=np.zeros((600, 19))))
    refused(lambda: read_npz(good, "trace", TRACE, limit=50_000), good, "at most 50000")
    small = tmp_path / "bool.npz"  # 10 kB on disk, 80 kB as float64
    small.write_bytes(_npz(t=np.arange(2.0), qpos=np.zeros((1000, 10), bool)))
    assert small.stat().st_size < 50_000
    refused(lambda: read_npz(small, "trace", TRACE, limit=50_000), small, "(as float64)")


def test_a_trace_is_read_exactly_and_its_damage_named(tmp_path):
    t, q = np.arange(7) * 0.008, np.random.default_rng(1).normal(size=(7, 19))
    cases = {
        "good": np.savez, "compressed": np.savez_compressed,
        "fortran": lambda p, t, qpos: np.savez(p, t=t, qpos=np.asfortranarray(qpos)),
    }
    for name, save in cases.items():
        p = tmp_path / f"{name}.npz"
        save(p, t=t, qpos=q)
        got = read_npz(p, "trace", TRACE)
        np.testing.assert_array_equal(got["t"], t)
        np.testing.assert_array_equal(got["qpos"], q)
        assert got["qpos"].dtype == np.float64
    good = (tmp_path / "good.npz").read_bytes()
    huge = _npy_member({"descr": "<f8", "fortran_order": False, "shape": (10**12, 19)},
                       b"\0" * 64)
    damaged = {
        "truncated": (good[: len(good) // 2], "is not a readable .npz (zip) file"),
        "structured": (_npz(t=t, qpos=np.zeros(7, dtype=[("a", float), ("b", int)])),
                       "array qpos holds [('a', '<f8'), ('b', '<i8')] values"),
        "object": (_npz(t=t, qpos=np.array([None] * 7, dtype=object)),
                   "array qpos holds object values"),
        "text": (_npz(t=t, qpos=np.array(["a"] * 7)), "array qpos holds <U1 values"),
        "huge": (_zip({"t.npy": _one_npy(t), "qpos.npy": huge}),
                 "claims shape (1000000000000, 19) of float64 (138 TiB) but holds 64 bytes"),
        "flat": (_npz(t=t, qpos=q.ravel()), "array qpos has shape (133,); 2 dimensions"),
        "missing": (_npz(t=t), "has no qpos array"),
        "not-npy": (_zip({"t.npy": b"hello", "qpos.npy": b"x"}), "array t cannot be read"),
    }
    for name, (data, words) in damaged.items():
        p = tmp_path / f"{name}.npz"
        p.write_bytes(data)
        refused(lambda p=p: read_npz(p, "trace", TRACE), p, words)


def test_a_log_ends_at_a_cut_last_line_and_names_any_other_bad_line(tmp_path):
    log = tmp_path / "generations.jsonl"
    log.write_bytes(b'{"generation": 0}\n{"generation": 1}\n{"genera')
    assert [k for k, _ in iter_jsonl(log, "generation log")] == [1, 2]
    for data, words in ((b'{"a": 1}\n[1, 2]\n', "line 2 holds an array, not a JSON object"),
                        (b'{"a": 1}\nnull\n', "line 2 holds null"),
                        (b'{"a": 1\n{"a": 2}\n', "line 1 is not JSON"),
                        (b'{"a": "\xff"}\n', "line 1 is not UTF-8 text"),
                        (b"[" * 100_000 + b"\n", "line 1 is nested too deeply"),
                        (b'{"a": "' + b"x" * 300_000 + b'"}\n', "line 1 is over 200000 bytes")):
        log.write_bytes(data)
        with pytest.raises(ParameterError) as exc:
            list(iter_jsonl(log, "generation log", line_limit=200_000))
        assert words in str(exc.value) and str(log) in str(exc.value), exc.value


def test_json_of_another_kind_is_named(tmp_path):
    p = tmp_path / "summary.json"
    for text, words in (("[1]", "holds an array, not an object"), ("7", "holds a number"),
                        ('{"a": NaN', "is not JSON"), ("1" * 5000, "is not JSON")):
        p.write_text(text)
        refused(lambda: read_json(p, "summary"), p, words)
    p.write_text('{"a": [1, 2]}')
    assert read_json(p, "summary") == {"a": [1, 2]}


def test_a_full_disk_is_one_line_naming_the_file(tmp_path):
    with pytest.raises(OSError) as exc, open("/dev/full", "w") as f:
        f.write("x")  # every write to /dev/full fails with ENOSPC, naming no file
        f.flush()
    e = exc.value
    assert e.errno == errno.ENOSPC and e.filename is None
    target = tmp_path / "checkpoint.json"
    assert os_error_text(e, target, "write") == (
        f"cannot write {target}: No space left on device (ENOSPC)")
    named = OSError(e.errno, e.strerror, str(target))  # as the writers name it
    assert os_error_text(named) == f"{target}: No space left on device (ENOSPC)"
    assert os_error_text(e) == "No space left on device (ENOSPC)"


# -- any byte string: read, or refused on one line naming the file ---------------------

def _one_line_or_read(fn, path: Path):
    try:
        return fn()
    except ParameterError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc), str(exc)
        return None


GOOD_NPZ = _npz(t=np.arange(5) * 0.008, qpos=np.zeros((5, 19)))


@st.composite
def _mutated(draw, base: bytes):
    data = bytearray(base)
    for _ in range(draw(st.integers(0, 8))):
        data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data[: draw(st.integers(0, len(data)))])


DESCRS = st.sampled_from(["<f8", "<i4", "|b1", ">f4", "<c16", "|O", "<U3", "|V8",
                          [("a", "<f8")], "<M8[s]"])
SHAPES = st.lists(st.integers(0, 10**13), max_size=3).map(tuple)


@st.composite
def _crafted_npz(draw):
    members = {}
    for name in draw(st.lists(st.sampled_from(["t", "qpos", "x"]), min_size=1, unique=True)):
        header = {"descr": draw(DESCRS), "fortran_order": draw(st.booleans()),
                  "shape": draw(SHAPES)}
        members[f"{name}.npy"] = _npy_member(header, draw(st.binary(max_size=300)))
    return _zip(members)


@PROPERTY
@given(data=st.one_of(st.binary(max_size=600), _mutated(GOOD_NPZ), _crafted_npz()))
def test_any_bytes_as_a_trace_are_read_or_refused_on_one_line(tmp_path, data):
    p = tmp_path / "trace.npz"
    p.write_bytes(data)
    got = _one_line_or_read(lambda: read_npz(p, "trace", TRACE), p)
    if got is not None:
        assert got["t"].ndim == 1 and got["qpos"].ndim == 2


JSONISH = st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(),
                       lambda c: st.lists(c, max_size=3)
                       | st.dictionaries(st.text(max_size=5), c, max_size=3), max_leaves=8)
LINES = st.lists(st.one_of(JSONISH.map(lambda v: json.dumps(v).encode()), st.binary(max_size=40)),
                 max_size=5)


@PROPERTY
@given(lines=LINES, end=st.booleans())
def test_any_bytes_as_a_log_are_read_or_refused_on_one_line(tmp_path, lines, end):
    p = tmp_path / "generations.jsonl"
    p.write_bytes(b"\n".join(lines) + (b"\n" if end and lines else b""))
    rows = _one_line_or_read(lambda: read_jsonl(p, "generation log"), p)
    assert rows is None or all(isinstance(r, dict) for r in rows)


@PROPERTY
@given(data=st.one_of(st.binary(max_size=300), JSONISH.map(lambda v: json.dumps(v).encode())))
def test_any_bytes_as_json_or_toml_are_read_or_refused_on_one_line(tmp_path, data):
    p = tmp_path / "file"
    p.write_bytes(data)
    got = _one_line_or_read(lambda: read_json(p, "summary"), p)
    assert got is None or isinstance(got, dict)
    got = _one_line_or_read(lambda: read_toml(p, "gait file"), p)
    assert got is None or isinstance(got, dict)


def test_a_folders_file_is_read_as_its_own_and_fields_are_checked(tmp_path):
    from zmpgait.io.readers import Number, check_fields, read_text

    (tmp_path / "real.txt").write_text("outside")
    (tmp_path / "link.txt").symlink_to(tmp_path / "real.txt")
    assert read_text(tmp_path / "link.txt", "file", 100) == "outside"  # a given file: followed
    with pytest.raises(ParameterError, match=r"link\.txt is a symbolic link; zmpgait reads "
                                             "a folder's own files"):
        read_text(tmp_path / "link.txt", "file", 100, follow=False)
    spec = {"a": {str: {"runs": [{"x": Number}, 1]}}, "b?": str}
    assert check_fields({"a": {"g": {"runs": [{"x": 1.5}]}}, "b": None}, spec, "f") is not None
    for obj, words in (([], "f: it is an array, not an object"),
                       ({}, "f: it has no field a"),
                       ({"a": {"g": {"runs": []}}}, "field a.g.runs holds 0 values"),
                       ({"a": {"g": {"runs": [{"x": True}]}}},
                        "field a.g.runs\\[0\\].x is true or false, not a number"),
                       ({"a": {}, "b": 5}, "field b is a number, not a string")):
        with pytest.raises(ParameterError, match=words):
            check_fields(obj, spec, "f")
