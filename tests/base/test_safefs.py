"""Writes that harm nothing else on the disk (real links, real FIFOs), and the
stop signals (real signals)."""

import os
import signal
import stat
import subprocess
import sys

import pytest

from zmpgait.io import safefs, signals
from zmpgait.io.jsonio import atomic_write, write_json
from zmpgait.io.safefs import UnsafeWrite


@pytest.fixture
def victim(tmp_path):
    v = tmp_path / "victim.txt"
    v.write_text("the user's file\n")
    return v


def _names(d):
    return sorted(p.name for p in d.iterdir())


def test_a_write_never_goes_through_a_link(tmp_path, victim):
    out = tmp_path / "out"
    out.mkdir()
    # the temporary names a writer might predict: links to the victim are never used
    for name in ("summary.json.tmp", ".summary.json.tmp", "best_gait.toml.tmp"):
        (out / name).symlink_to(victim)
    write_json(out / "summary.json", {"a": 1})
    atomic_write(out / "best_gait.toml", "x = 1\n")
    assert victim.read_text() == "the user's file\n"
    assert all((out / n).is_symlink() for n in ("summary.json.tmp", "best_gait.toml.tmp"))
    assert not any(n.endswith(".tmp") and not (out / n).is_symlink() for n in _names(out))
    # the target itself a link: refused on one line, nothing changed
    (out / "metrics.json").symlink_to(victim)
    (out / "dangling.json").symlink_to(tmp_path / "nowhere.json")
    for name in ("metrics.json", "dangling.json"):
        with pytest.raises(UnsafeWrite) as e:
            write_json(out / name, {"a": 1})
        assert str(e.value) == (f"{out / name} is a symbolic link; zmpgait does not write "
                                "through links")
        assert (out / name).is_symlink()
    assert victim.read_text() == "the user's file\n"
    assert not (tmp_path / "nowhere.json").exists()
    # every writer of the module refuses it too
    for write in (lambda p: safefs.write_bytes(p, b"x"), lambda p: safefs.copy_file(victim, p),
                  lambda p: safefs.temp_beside(p), lambda p: safefs.replace(victim, p)):
        with pytest.raises(UnsafeWrite, match="symbolic link"):
            write(out / "metrics.json")
    assert victim.read_text() == "the user's file\n" and (out / "metrics.json").is_symlink()


def test_os_replace_replaces_a_link_never_its_target(tmp_path, victim):
    """The premise of the writers: a rename over a link replaces the link."""
    link = tmp_path / "link"
    link.symlink_to(victim)
    new = tmp_path / "new"
    new.write_text("new")
    os.replace(new, link)
    assert not link.is_symlink() and link.read_text() == "new"
    assert victim.read_text() == "the user's file\n"


def test_atomic_file_leaves_old_or_new_and_no_temporary(tmp_path):
    p = tmp_path / "f.json"
    safefs.write_text(p, "old")
    with pytest.raises(RuntimeError), safefs.atomic_file(p) as f:
        f.write(b"half")
        raise RuntimeError("crash in the middle")
    assert p.read_text() == "old" and _names(tmp_path) == ["f.json"]
    with safefs.atomic_file(p, "w", newline="") as f:
        f.write("new")
    assert p.read_text() == "new" and _names(tmp_path) == ["f.json"]
    # a new file has the mode an ordinary write gives it (0666 less the umask)
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask
    # a folder or a FIFO where the file goes: refused, left alone
    (tmp_path / "dir.json").mkdir()
    os.mkfifo(tmp_path / "fifo.json")
    for name, words in (("dir.json", "is a folder"), ("fifo.json", "not a regular file")):
        with pytest.raises(UnsafeWrite, match=words):
            safefs.write_text(tmp_path / name, "x")
    # a full disk, or a folder that is not there, names the file, not its temporary
    with pytest.raises(FileNotFoundError) as e:
        safefs.write_text(tmp_path / "no" / "x.json", "x")
    assert e.value.filename == str(tmp_path / "no" / "x.json")


def test_append_and_truncate_refuse_links_and_fifos_without_hanging(tmp_path, victim):
    log = tmp_path / "log.jsonl"
    safefs.write_text(log, "a\n")
    assert safefs.append(log, b"b\n") == 4 and log.read_text() == "a\nb\n"
    safefs.truncate(log, 2)
    assert log.read_text() == "a\n"
    link = tmp_path / "link.jsonl"
    link.symlink_to(victim)
    fifo = tmp_path / "fifo.jsonl"
    os.mkfifo(fifo)
    for path, words in ((link, "is a symbolic link"), (fifo, "not a regular file")):
        with pytest.raises(UnsafeWrite, match=words):
            safefs.append(path, b"x\n")
        with pytest.raises(UnsafeWrite, match=words):
            safefs.truncate(path, 0)
    assert victim.read_text() == "the user's file\n"


def test_output_folders_that_are_links(tmp_path, victim):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "to-folder").symlink_to(real)
    assert safefs.make_folder(tmp_path / "to-folder") == tmp_path / "to-folder"  # allowed
    (tmp_path / "to-file").symlink_to(victim)
    (tmp_path / "to-nothing").symlink_to(tmp_path / "nothing")
    for name in ("to-file", "to-nothing"):
        with pytest.raises(UnsafeWrite, match=r"is a symbolic link to .*, not to a folder"):
            safefs.make_folder(tmp_path / name)
    assert not (tmp_path / "nothing").exists()
    (real / "trace.npz").symlink_to(victim)
    with pytest.raises(UnsafeWrite, match=r"trace\.npz is a symbolic link"):
        safefs.check_targets(real, ["metrics.json", "trace.npz"])


def test_only_set_aside_folders_the_project_made_are_deleted(tmp_path):
    # the user's folders, whatever their names
    for name in (".replaced.123", safefs.SET_ASIDE_PREFIX + "mine"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.toml").write_text("mine")
        assert not safefs.is_set_aside(tmp_path / name)
        assert not safefs.remove_set_aside(tmp_path / name, ["config.toml"])
        assert (tmp_path / name / "config.toml").read_text() == "mine"
    # one of the project's: its files go; anything else in it stays, and the folder too
    d = safefs.set_aside_folder(tmp_path)
    assert safefs.is_set_aside(d) and d.name.startswith(safefs.SET_ASIDE_PREFIX)
    (d / "config.toml").write_text("old run")
    (d / "notes").mkdir()
    assert not safefs.remove_set_aside(d, ["config.toml", "notes"])
    assert _names(d) == [safefs.SET_ASIDE_MARKER, "notes"]
    (d / "notes").rmdir()
    assert safefs.remove_set_aside(d, ["config.toml"]) and not d.exists()
    # a marker that is a link is no marker
    fake = tmp_path / (safefs.SET_ASIDE_PREFIX + "fake")
    fake.mkdir()
    real = safefs.set_aside_folder(tmp_path)
    (fake / safefs.SET_ASIDE_MARKER).symlink_to(real / safefs.SET_ASIDE_MARKER)
    assert not safefs.is_set_aside(fake)


def test_stop_signals_raise_stopped_once(monkeypatch):
    saved = {s: signal.getsignal(s) for s in (*signals.STOP_SIGNALS, signal.SIGINT)}
    try:
        signals.install()
        with pytest.raises(KeyboardInterrupt) as e:
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10_000_000):  # the handler runs at the next bytecode
                pass
        assert isinstance(e.value, signals.Stopped) and e.value.signum == signal.SIGTERM
        assert signals.exit_status(e.value) == 143
        assert signals.stopped_words(e.value) == "stopped by SIGTERM"
        os.kill(os.getpid(), signal.SIGHUP)  # while stopping: ignored
        assert signals.received() == signal.SIGTERM
        signals.install()  # a new command
        assert signals.stop_signal() is None
        with pytest.raises(KeyboardInterrupt) as e:  # Ctrl-C: as ever, and recorded
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10_000_000):
                pass
        assert not isinstance(e.value, signals.Stopped)
        assert signals.stop_signal() == signal.SIGINT
        assert signals.exit_status(e.value) == 130 and signals.stopped_words() == "interrupted"
        signals.install()
        signals.done()  # the command has ended: the process is exiting, a stop is ignored
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(1_000_000):
            pass
        assert signals.stop_signal() is None
    finally:
        for s, h in saved.items():
            signal.signal(s, h)


def test_an_ignored_hangup_stays_ignored():
    """``nohup zmpgait ...``: SIGHUP stays ignored, SIGTERM stops."""
    code = ("import os, signal\n"
            "signal.signal(signal.SIGHUP, signal.SIG_IGN)\n"
            "from zmpgait.io import signals\n"
            "signals.install()\n"
            "os.kill(os.getpid(), signal.SIGHUP)\n"
            "try:\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "    while True: pass\n"
            "except KeyboardInterrupt as e:\n"
            "    raise SystemExit(signals.exit_status(e))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert res.returncode == 143, res.stderr
