"""``zmpgait walk --out`` writes through no link, and a stop signal ends a walk
cleanly (real links, real signals)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from zmpgait.experiments.walk import WALK_FILES, run_walk, write_walk
from zmpgait.gait.presets import zmp_trot
from zmpgait.io.safefs import UnsafeWrite, write_marker
from zmpgait.sim.trial import TrialConfig

VICTIM = "the user's file\n"


def test_walk_out_writes_through_no_link(tmp_path, sim):
    result = run_walk(zmp_trot(), trial=TrialConfig(duration=0.5), sim=sim)
    out = tmp_path / "out"
    out.mkdir()
    write_marker(out, "walk")  # a walk folder (the walk's own: written into again)
    victims = {}
    for name in WALK_FILES:  # the temporary names a writer could predict
        for tmp in (f"{name}.tmp", f".{name}.tmp"):
            victims[tmp] = tmp_path / f"victim-{tmp}"
            victims[tmp].write_text(VICTIM)
            (out / tmp).symlink_to(victims[tmp])
    assert sorted(p.name for p in write_walk(result, out)) == sorted(WALK_FILES)
    assert all(v.read_text() == VICTIM for v in victims.values())
    assert all((out / n).is_file() and not (out / n).is_symlink() for n in WALK_FILES)
    # an entry that is a link: refused, naming it, before anything is written
    again = tmp_path / "again"
    again.mkdir()
    write_marker(again, "walk")
    (again / "trace.npz").symlink_to(victims["trace.npz.tmp"])
    with pytest.raises(UnsafeWrite) as e:
        write_walk(result, again)
    assert str(e.value) == (f"{again / 'trace.npz'} is a symbolic link; zmpgait does not "
                            "write through links")
    assert sorted(p.name for p in again.iterdir()) == [".zmpgait-walk", "trace.npz"]
    assert victims["trace.npz.tmp"].read_text() == VICTIM


def _handles_sigterm(pid: int) -> bool:
    """Whether the process has its SIGTERM handler installed (from /proc)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))
    except OSError:
        pass
    return False


@pytest.mark.e2e
def test_sigterm_stops_a_walk_on_one_line(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "zmpgait.cli", "walk", "--duration", "60",
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while not _handles_sigterm(proc.pid) and time.time() < deadline:
            time.sleep(0.01)
        time.sleep(0.3)  # into the command (a trial ends its C loop before it stops)
        os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert err.strip() == "zmpgait: stopped by SIGTERM"
    assert not out.exists()  # stopped before anything was written


def test_a_stop_that_an_extension_turns_into_its_own_error_still_stops(monkeypatch, capsys):
    """A SIGTERM that lands inside a C extension's import (MuJoCo's module set-up
    turns the raised stop into "ImportError: initialization failed") stops the
    command on its one line and status 143, not with that traceback."""
    import zmpgait.cli as cli
    from zmpgait.io import signals

    def app(**_):
        try:
            os.kill(os.getpid(), signal.SIGTERM)  # the handler raises Stopped here
            time.sleep(5)
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    monkeypatch.setattr(cli, "app", app)
    monkeypatch.setattr(sys, "argv", ["zmpgait", "walk"])
    old = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        assert cli.main() == 143
    finally:
        signal.signal(signal.SIGTERM, old)
        signals.done()
    assert capsys.readouterr().err.strip() == "zmpgait: stopped by SIGTERM"


@pytest.mark.e2e
def test_walk_out_writes_only_into_a_folder_of_its_own(tmp_path, monkeypatch):
    """A folder holding a user's gait.toml is refused, the file unchanged (with --force
    too: it is not all of an older walk folder); an empty or absent folder becomes the
    walk's (its marker) and is written again; /, the home folder are never written."""
    from typer.testing import CliRunner

    from zmpgait.cli import app

    def walk(*args):
        res = CliRunner().invoke(app, ["walk", "--duration", "0.3", *args])
        assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
        return res

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "gait.toml").write_text(VICTIM)
    for force in ([], ["--force"]):
        res = walk("--out", str(mine), *force)
        assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
        assert "holds files that are not a zmpgait walk's (gait.toml" in res.output
    assert sorted(os.listdir(mine)) == ["gait.toml"] and (mine / "gait.toml").read_text() == VICTIM
    out = tmp_path / "out"
    for _ in range(2):  # absent, then its own
        res = walk("--out", str(out))
        assert res.exit_code == 0, res.output
    assert sorted(os.listdir(out)) == [".zmpgait-walk", *sorted(WALK_FILES)]
    # what an older zmpgait's walk left (no marker): replaced with --force only
    (out / ".zmpgait-walk").unlink()
    assert walk("--out", str(out)).exit_code == 2
    assert walk("--out", str(out), "--force").exit_code == 0
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    for folder, words in (("/", "is the root folder /"), (str(home), "is the home folder")):
        res = walk("--out", folder)
        assert res.exit_code == 2 and words in res.output, res.output
    assert os.listdir(home) == []
