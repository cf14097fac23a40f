"""Nothing on the user's disk is harmed by a run: no write through a link, no
deletion of what the run did not make, no resume that discards a log, and
SIGTERM / SIGHUP stop a run as Ctrl-C does (real links, real signals)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from zmpgait.cli import app
from zmpgait.evolution.config import EvolveConfig, load_config
from zmpgait.evolution.run import Evolution, RunFolderError
from zmpgait.io.safefs import SET_ASIDE_PREFIX

TINY = """\
[ga]
population = 4
generations = 2
[trial]
duration = 1.0
[run]
check = false
evaluator = "serial"
"""
CLI = [sys.executable, "-m", "zmpgait.cli"]
VICTIM = "the user's file\n"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> tuple[Path, EvolveConfig]:
    """A finished tiny run (4 individuals, 2 generations, 1 s trials) and its config."""
    root = tmp_path_factory.mktemp("tiny")
    (root / "tiny.toml").write_text(TINY)
    cfg = load_config(root / "tiny.toml")
    Evolution(cfg, root / "run").run()
    return root / "run", cfg


def _bytes(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())
            if p.is_file() and not p.is_symlink() and p.name != ".lock"}


def _victims(tmp_path: Path, names) -> dict[str, Path]:
    out = {}
    for name in names:
        v = tmp_path / f"victim-{name}"
        v.write_text(VICTIM)
        out[name] = v
    return out


def _stop_at_first_generation(p):
    raise KeyboardInterrupt


@pytest.mark.e2e
def test_a_run_writes_through_no_link_and_deletes_only_its_own(tmp_path, tiny):
    _, cfg = tiny
    run = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        Evolution(cfg, run).run(progress=_stop_at_first_generation)
    # links at every temporary name a writer could predict, to the user's files
    tmps = [f"{n}.tmp" for n in ("checkpoint.json", "summary.json", "best_gait.toml",
                                 "config.toml", "learning_curve.png")]
    tmps += [f".{n}" for n in tmps]
    victims = _victims(tmp_path, tmps)
    for name, v in victims.items():
        (run / name).symlink_to(v)
    # the user's folders named like set-aside ones
    for name in (".replaced.1", SET_ASIDE_PREFIX + "mine"):
        (run / name).mkdir()
        (run / name / "config.toml").write_text(VICTIM)
    # resumed on another evaluator: config.toml, checkpoints and the results are written
    Evolution.resume(run, evaluator="threaded").run()
    assert 'evaluator = "threaded"' in (run / "config.toml").read_text()
    assert all(v.read_text() == VICTIM for v in victims.values())
    assert all((run / name).is_symlink() for name in victims)
    # started over (--force): the old run is set aside, then deleted at the first
    # checkpoint, and nothing else
    with pytest.raises(KeyboardInterrupt):
        Evolution(cfg, run, force=True).run(progress=_stop_at_first_generation)
    assert all(v.read_text() == VICTIM for v in victims.values())
    for name in (".replaced.1", SET_ASIDE_PREFIX + "mine"):
        assert (run / name / "config.toml").read_text() == VICTIM
    assert [p.name for p in run.iterdir() if p.name.startswith(SET_ASIDE_PREFIX)] == \
        [SET_ASIDE_PREFIX + "mine"]
    # an output or a log that is a link: refused on one line naming it, nothing written
    before = _bytes(run)
    for name in ("summary.json", "checkpoint.json", "individuals.jsonl"):
        link = run / name
        keep = tmp_path / f"kept-{name}"
        if link.exists():
            os.replace(link, keep)
        link.symlink_to(victims["summary.json.tmp"])
        for start in (lambda: Evolution.resume(run),
                      lambda: Evolution(cfg, run, force=True)):
            with pytest.raises(RunFolderError, match=f"{link} is a symbolic link; zmpgait "
                                                     "does not write through links"):
                start()
        link.unlink()
        if keep.exists():
            os.replace(keep, link)
    assert _bytes(run) == before
    assert all(v.read_text() == VICTIM for v in victims.values())


@pytest.mark.e2e
def test_a_resume_never_empties_logs_without_a_checkpoint(tmp_path, tiny):
    src, _ = tiny
    run = tmp_path / "run"
    shutil.copytree(src, run)
    (run / "checkpoint.json").unlink()
    c = run / "config.toml"  # as in an edited config: the run must not start over
    c.write_text(c.read_text().replace("duration = 1.0", "duration = 1.5"))
    before = _bytes(run)
    n = len((run / "individuals.jsonl").read_text().splitlines())
    with pytest.raises(RunFolderError, match=f"has no checkpoint.json but individuals.jsonl "
                                             f"holds {n} lines and generations.jsonl holds 3 "
                                             "lines, more than a run's first round: the run "
                                             "cannot resume"):
        Evolution.resume(run)
    res = CliRunner().invoke(app, ["evolve", "--resume", str(run), "--no-progress"])
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
    assert "restore checkpoint.json, or start the run over with --force" in res.output
    assert _bytes(run) == before
    # logs with nothing in them: nothing to lose, the run starts from its beginning
    for name in ("individuals.jsonl", "generations.jsonl"):
        (run / name).write_text("")
    ev = Evolution.resume(run)
    assert ev.trials == 0
    ev.lock.release()


@pytest.mark.e2e
def test_resuming_a_finished_run_leaves_its_files_as_they_were(tmp_path, tiny):
    src, _ = tiny
    run = tmp_path / "run"
    shutil.copytree(src, run)
    summary = json.loads((run / "summary.json").read_text())
    summary["worker_restarts"] = 1  # as a run that survived a worker's death records it
    (run / "summary.json").write_text(json.dumps(summary, indent=2))
    before = _bytes(run)
    res = CliRunner().invoke(app, ["evolve", "--resume", str(run), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert _bytes(run) == before
    assert Evolution.resume(run).run() == summary  # what it returns: the stored summary
    # a run killed between its last checkpoint and its summary: the summary is written
    (run / "summary.json").unlink()
    again = Evolution.resume(run).run()
    assert json.loads((run / "summary.json").read_text())["best_fitness"] == \
        again["best_fitness"] == summary["best_fitness"]


def _generation(run: Path) -> int:
    try:
        return json.loads((run / "checkpoint.json").read_text())["ga"]["generation"]
    except (FileNotFoundError, json.JSONDecodeError, KeyError):
        return -1


def _children(pid: int) -> list[int]:
    from tests.evolution.test_runs import _children

    return _children(pid)


@pytest.mark.e2e
@pytest.mark.parametrize(("sig", "group"), [(signal.SIGTERM, False), (signal.SIGHUP, True)],
                         ids=["SIGTERM", "SIGHUP-to-the-group"])
def test_stop_signals_stop_a_run_cleanly(tmp_path, sig, group):
    """``kill PID`` (systemd, docker stop) and a closed terminal (SIGHUP to the whole
    process group): one line, status 128 + the signal, the lock free, the checkpoint
    intact, no leaked semaphores, no worker left."""
    cfg = tmp_path / "long.toml"
    cfg.write_text(TINY.replace("generations = 2", "generations = 400")
                   .replace('evaluator = "serial"', 'evaluator = "process"\nthreads = 2'))
    run = tmp_path / "run"
    proc = subprocess.Popen([*CLI, "evolve", "--config", str(cfg), "--out", str(run),
                             "--no-progress"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.time() + 120
        while _generation(run) < 1 and time.time() < deadline and proc.poll() is None:
            time.sleep(0.02)
        family = _children(proc.pid)
        (os.killpg if group else os.kill)(proc.pid, sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + sig, err
    name = signal.Signals(sig).name
    assert len(err.strip().splitlines()) == 1, err  # no traceback, no resource warning
    assert err.strip().startswith(f"stopped by {name} after generation ")
    assert err.strip().endswith(f"continue with: zmpgait evolve --resume {run}")
    assert (run / ".lock").read_text() == ""  # released: no dead PID in it
    time.sleep(0.5)
    assert not [p for p in family if Path(f"/proc/{p}").exists()
                and Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"]
    ev = Evolution.resume(run)  # the checkpoint is intact
    assert ev.ga.generation >= 1
    ev.lock.release()


def test_the_lock_is_never_taken_through_a_link_or_a_fifo(tmp_path):
    from zmpgait.evolution.run import RunLock

    v = tmp_path / "victim"
    v.write_text(VICTIM)
    link, fifo = tmp_path / "link", tmp_path / "fifo"
    for d in (link, fifo):
        d.mkdir()
    (link / ".lock").symlink_to(v)
    os.mkfifo(fifo / ".lock")
    for d, words in ((link, "is a symbolic link"), (fifo, "is not a regular file")):
        with pytest.raises(RunFolderError, match=words):
            RunLock(d)
    assert v.read_text() == VICTIM


# A run's process, stopped by a signal it sends itself at one exact point: when the
# writer is about to rename a fsync'ed temporary file over the given name (the logs of
# the round are written; the checkpoint is not yet).
AT_RENAME = """\
import os, signal, sys
from zmpgait.io import safefs
real, name, left, sig = safefs.replace, sys.argv[1], int(sys.argv[2]), sys.argv[3]
def replace(tmp, path):
    global left
    if os.path.basename(str(path)) == name:
        left -= 1
        if left == 0:
            os.kill(os.getpid(), getattr(signal, sig))
    return real(tmp, path)
safefs.replace = replace
from zmpgait.cli import main
sys.argv = ["zmpgait", *sys.argv[4:]]
sys.exit(main())
"""


def _stopped_at(name: str, nth: int, sig: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", AT_RENAME, name, str(nth), sig, *args],
                          capture_output=True, text=True, timeout=300)


def _results(run: Path) -> tuple[str, str, float]:
    return ((run / "individuals.jsonl").read_text(), (run / "best_gait.toml").read_text(),
            json.loads((run / "summary.json").read_text())["best_fitness"])


@pytest.mark.e2e
@pytest.mark.parametrize("nth", [1, 2], ids=["before-the-first-checkpoint", "before-the-second"])
def test_a_run_killed_before_a_checkpoint_rename_resumes_to_the_same_end(tmp_path, tiny, nth):
    """kill -9 once a round's logs are written and its checkpoint is a temporary file
    not yet renamed: the first round (no checkpoint at all: the run starts again from
    its beginning, the logs cut to nothing, the temporary file removed) and a later one."""
    src, _ = tiny
    (tmp_path / "tiny.toml").write_text(TINY)
    run = tmp_path / "run"
    res = _stopped_at("checkpoint.json", nth, "SIGKILL", "evolve", "--config",
                      str(tmp_path / "tiny.toml"), "--out", str(run), "--no-progress")
    assert res.returncode == -signal.SIGKILL, res.stderr
    assert [p.name for p in run.glob(".checkpoint.json.*.tmp")], sorted(os.listdir(run))
    assert (run / "checkpoint.json").exists() == (nth > 1)
    assert (run / "individuals.jsonl").stat().st_size > 0
    res = subprocess.run([*CLI, "evolve", "--resume", str(run), "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert not list(run.glob(".*.tmp"))
    assert _results(run) == _results(src)


@pytest.mark.e2e
def test_a_stop_before_the_first_checkpoint_says_what_is_left(tmp_path, tiny):
    """SIGTERM before the first checkpoint: a new run is undone (its folder removed), and
    the message says so; a run resumed from its start keeps its folder and says resume."""
    (tmp_path / "tiny.toml").write_text(TINY)
    run = tmp_path / "run"
    args = ["evolve", "--config", str(tmp_path / "tiny.toml"), "--out", str(run),
            "--no-progress"]
    res = _stopped_at("checkpoint.json", 1, "SIGTERM", *args)
    assert res.returncode == 128 + signal.SIGTERM, res.stderr
    assert not run.exists()
    assert res.stderr.strip() == (f"stopped by SIGTERM before the run's first checkpoint: "
                                  f"nothing of it is kept ({run} is as it was before the "
                                  "command); run the same command again to start it")
    _stopped_at("checkpoint.json", 1, "SIGKILL", *args)  # the folder, no checkpoint
    res = _stopped_at("checkpoint.json", 1, "SIGTERM", "evolve", "--resume", str(run),
                      "--no-progress")
    assert res.returncode == 128 + signal.SIGTERM, res.stderr
    assert res.stderr.strip().endswith(f"{run} keeps its config and no generation; start it "
                                       f"from the beginning with: zmpgait evolve --resume "
                                       f"{run}")
    assert (run / "config.toml").exists()


def _started(run: Path, proc: subprocess.Popen) -> None:
    """Wait until the command has made its run folder (its marker): the run begins."""
    while not (run / ".zmpgait-run").exists() and proc.poll() is None:
        time.sleep(0.005)


@pytest.mark.slow
def test_twenty_runs_killed_at_random_moments_all_resume_to_the_same_end(tmp_path):
    """kill -9 at a moment drawn uniformly over an uninterrupted run's time (from its
    folder's making to the command's end; 10 generations), 20 times: each resumes with
    --resume and ends with the uninterrupted run's log, best gait and fitness."""
    import random

    (tmp_path / "tiny.toml").write_text(TINY.replace("generations = 2", "generations = 10"))
    args = ["evolve", "--config", str(tmp_path / "tiny.toml"), "--no-progress"]
    ref = tmp_path / "ref"
    proc = subprocess.Popen([*CLI, *args, "--out", str(ref)], stdout=subprocess.DEVNULL)
    _started(ref, proc)
    t0 = time.perf_counter()
    assert proc.wait(timeout=300) == 0
    span = time.perf_counter() - t0
    rng, outcomes = random.Random(33), []
    for k in range(20):
        run = tmp_path / f"run{k}"
        proc = subprocess.Popen([*CLI, *args, "--out", str(run)], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        _started(run, proc)
        try:
            proc.wait(timeout=rng.uniform(0.0, span))
            outcomes.append("finished")
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            outcomes.append("killed" if (run / "checkpoint.json").exists() else "no checkpoint")
        res = subprocess.run([*CLI, "evolve", "--resume", str(run), "--no-progress"],
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, (k, outcomes[-1], res.stderr)
        assert _results(run) == _results(ref), (k, outcomes[-1])
    assert outcomes.count("finished") <= 5, outcomes  # the kills hit the runs


@pytest.mark.e2e
def test_force_replaces_only_a_run_folder_zmpgait_made(tmp_path, tiny):
    """--force takes a folder by its .zmpgait-run marker, or (an older zmpgait's run,
    made before the marker) by a checkpoint whose digests match its logs; never a folder
    that merely holds a run's file names."""
    src, cfg = tiny
    mine = tmp_path / "mine"
    mine.mkdir()
    for name in ("config.toml", "individuals.jsonl", "generations.jsonl", "summary.json",
                 "learning_curve.png"):
        (mine / name).write_text(VICTIM)
    forged = tmp_path / "forged"  # a run's files, the logs not those its checkpoint saw
    shutil.copytree(src, forged)
    (forged / ".zmpgait-run").unlink()
    with (forged / "individuals.jsonl").open("r+") as f:
        f.write("X")
    for folder in (mine, forged):
        before = _bytes(folder)
        with pytest.raises(RunFolderError, match="is not a zmpgait run folder"):
            Evolution(cfg, folder, force=True)
        assert _bytes(folder) == before
    assert not (mine / ".lock").exists()
    older = tmp_path / "older"
    shutil.copytree(src, older)
    (older / ".zmpgait-run").unlink()
    Evolution(cfg, older, force=True).run()
    assert (older / ".zmpgait-run").is_file()
    assert (older / "individuals.jsonl").read_text() == (src / "individuals.jsonl").read_text()
