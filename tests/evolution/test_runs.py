"""Run folders that nothing corrupts: one writer, checked resumes, worker deaths
survived, no orphans (real processes, real SIGKILLs)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.evolution.test_evolve import SMALL
from zmpgait.evolution.config import load_config
from zmpgait.evolution.run import Evolution, RunFolderError, RunLock

LONG = SMALL.replace("generations = 6", "generations = 400")
CLI = [sys.executable, "-m", "zmpgait.cli"]


def _children(pid: int) -> list[int]:
    """PIDs whose parent is ``pid`` (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait(cond, timeout: float = 120.0, step: float = 0.02) -> bool:
    end = time.time() + timeout
    while time.time() < end:
        if cond():
            return True
        time.sleep(step)
    return False


def _generation(run: Path) -> int:
    try:
        return json.loads((run / "checkpoint.json").read_text())["ga"]["generation"]
    except (FileNotFoundError, json.JSONDecodeError, KeyError):
        return -1


def _start(config: Path, run: Path) -> subprocess.Popen:
    return subprocess.Popen([*CLI, "evolve", "--config", str(config), "--out", str(run),
                             "--no-progress"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def _files(d: Path):
    """What a run's result is (generations.jsonl also holds wall times)."""
    gens = [{k: v for k, v in json.loads(line).items() if k != "wall_s"}
            for line in (d / "generations.jsonl").open()]
    return (d / "individuals.jsonl").read_text(), gens, (d / "best_gait.toml").read_text()


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished small run, and its config file."""
    root = tmp_path_factory.mktemp("finished")
    cfg = root / "small.toml"
    cfg.write_text(SMALL)
    Evolution(load_config(cfg), root / "run").run()
    return root / "run", cfg


@pytest.mark.e2e
def test_one_run_per_folder_and_a_killed_runs_lock_is_taken_over(tmp_path):
    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG)
    run = tmp_path / "run"
    proc = _start(cfg, run)
    try:
        assert _wait(lambda: _generation(run) >= 1)
        for args in (["--resume", str(run)],
                     ["--config", str(cfg), "--out", str(run), "--force"]):
            res = subprocess.run([*CLI, "evolve", *args, "--no-progress"],
                                 capture_output=True, text=True)
            assert res.returncode == 2
            assert res.stderr.strip() == (f"zmpgait: error: run folder {run} is in use by "
                                          f"process {proc.pid} (one run per folder; wait for "
                                          "it or stop it)")
        assert (run / "individuals.jsonl").stat().st_size > 0  # --force deleted nothing
        with pytest.raises(RunFolderError, match=f"in use by process {proc.pid}"):
            RunLock(run)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    # the kernel dropped the killed run's lock: a resume takes it over
    ev = Evolution.resume(run)
    assert (run / ".lock").read_text().strip() == str(os.getpid())
    ev.lock.release()


def _resume_error(run: Path) -> str:
    res = subprocess.run([*CLI, "evolve", "--resume", str(run), "--no-progress"],
                         capture_output=True, text=True)
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    return res.stderr


@pytest.mark.e2e
def test_resume_refuses_what_it_cannot_trust_and_never_pads_a_log(tmp_path, finished):
    src, _ = finished
    cases = {}
    # a log cut shorter than the checkpoint covers
    cut = tmp_path / "cut"
    shutil.copytree(src, cut)
    log = cut / "individuals.jsonl"
    log.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    before = log.read_bytes()
    cases["cut"] = (cut, "the log was cut or lost")
    # a log whose covered part was edited
    edited = tmp_path / "edited"
    shutil.copytree(src, edited)
    g = edited / "generations.jsonl"
    g.write_text(g.read_text().replace('"generation": 1', '"generation": 9', 1))
    cases["edited"] = (edited, "the log was edited")
    # an edited config
    conf = tmp_path / "config"
    shutil.copytree(src, conf)
    c = conf / "config.toml"
    c.write_text(c.read_text().replace("population = 8", "population = 12")
                 .replace("seed = 3", "seed = 5"))
    cases["config"] = (conf, "differs from the config the run started with (ga.population: 8 "
                             "when the run started (checkpoint.json), 12 now; run.seed: 3 when "
                             "the run started (checkpoint.json), 5 now)")
    # damaged checkpoints
    for name, text in (("list", "[]"), ("null", "null"), ("empty", ""), ("cut-json", '{"ga"'),
                       ("no-ga", '{"version": 2, "trials": 3}')):
        d = tmp_path / f"ckpt-{name}"
        shutil.copytree(src, d)
        (d / "checkpoint.json").write_text(text)
        cases[name] = (d, "checkpoint.json")
    for name, (d, words) in cases.items():
        assert words in _resume_error(d), name
    assert log.read_bytes() == before and b"\0" not in log.read_bytes()
    # the untouched copy resumes (it is finished: only re-summarised)
    ok = tmp_path / "ok"
    shutil.copytree(src, ok)
    res = subprocess.run([*CLI, "evolve", "--resume", str(ok), "--no-progress"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert _files(ok) == _files(src)


@pytest.mark.e2e
def test_a_killed_worker_is_replaced_and_the_run_is_unchanged(tmp_path, finished):
    ref, cfg = finished
    run = tmp_path / "run"
    proc = subprocess.Popen([*CLI, "evolve", "--config", str(cfg), "--out", str(run),
                             "--no-progress"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert _wait(lambda: _generation(run) >= 1 and len(_workers(proc.pid)) == 2)
        os.kill(_workers(proc.pid)[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        assert json.loads((run / "summary.json").read_text())["worker_restarts"] == 1
    finally:
        if proc.poll() is None:
            proc.kill()
    assert _files(run) == _files(ref)


def _workers(pid: int) -> list[int]:
    return [c for c in _children(pid)
            if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()]


@pytest.mark.e2e
@pytest.mark.parametrize("when", ["at-start", "mid-run"])
def test_workers_end_with_their_parent(tmp_path, when):
    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG)
    run = tmp_path / "run"
    proc = _start(cfg, run)
    try:
        if when == "at-start":  # while the workers are still importing
            assert _wait(lambda: len(_children(proc.pid)) >= 2, step=0.005)
        else:
            assert _wait(lambda: _generation(run) >= 1)
        family = _children(proc.pid)
        assert family
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert _wait(lambda: not any(_alive(p) for p in family), timeout=2.0), \
        [p for p in family if _alive(p)]


@pytest.mark.e2e
def test_out_is_never_someone_elses_folder(tmp_path, finished):
    _, cfg = finished
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "summary.json").write_text("my notes")
    for force in ([], ["--force"]):
        res = subprocess.run([*CLI, "evolve", "--config", str(cfg), "--out", str(mine),
                              "--no-progress", *force], capture_output=True, text=True)
        assert res.returncode == 2 and "is not a zmpgait run folder" in res.stderr
    assert (mine / "summary.json").read_text() == "my notes"
    assert sorted(p.name for p in mine.iterdir()) == ["summary.json"]  # nothing added


@pytest.mark.e2e
def test_ctrl_c_stops_a_run_quietly_and_it_resumes(tmp_path):
    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG)
    run = tmp_path / "run"
    proc = subprocess.Popen([*CLI, "evolve", "--config", str(cfg), "--out", str(run),
                             "--no-progress"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    assert _wait(lambda: _generation(run) >= 1)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C sends: the whole group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and f"--resume {run}" in err
    ev = Evolution.resume(run)  # the checkpoint is intact
    assert ev.ga.generation >= 1
    ev.lock.release()


def _snapshot(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != ".lock"}


def _edit(state: dict, path: str, value) -> dict:
    keys = path.split(".")
    node = state
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    if value is _DELETE:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return state


_DELETE = object()


@pytest.mark.parametrize(("path", "value", "words"), [
    ("ga.generation", 1e300, "ga.generation"),
    ("ga.generation", -5, "ga.generation"),
    ("ga.phase", "bogus", "ga.phase"),
    ("ga.fitness", "short", "ga.fitness"),
    ("ga.fitness", "all-null", "no valid individual"),
    ("ga.population.0.0", float("nan"), "ga.population"),
    ("ga.population.0.0", 1e6, "outside its bounds"),
    ("ga.rng.state.state", 2 ** 200, "ga.rng"),
    ("ga.evals.0", 0, "ga.evals"),
    ("trials", 10 ** 30, "'trials'"),
    ("wall_s", float("inf"), "'wall_s'"),
    ("config_toml", 7, "'config_toml'"),
    ("individuals_sha256", _DELETE, "'individuals_sha256'"),
    ("seed_eval", "x", "'seed_eval'"),
    ("best_record", [1], "'best_record'"),
    ("best_record.metrics", "x", "'best_record'"),
])
def test_every_checkpoint_field_is_checked_before_anything_changes(tmp_path, finished, path,
                                                                    value, words):
    src, _ = finished
    run = tmp_path / "run"
    shutil.copytree(src, run)
    ck = run / "checkpoint.json"
    state = json.loads(ck.read_text())
    if value == "short":
        state["ga"]["fitness"] = state["ga"]["fitness"][:-1]
    elif value == "all-null":
        state["ga"]["fitness"] = [None] * len(state["ga"]["fitness"])
    else:
        _edit(state, path, value)
    ck.write_text(json.dumps(state))
    before = _snapshot(run)
    with pytest.raises(RunFolderError, match=r"checkpoint\.json") as e:
        Evolution.resume(run)
    assert words in str(e.value) and "\n" not in str(e.value)
    assert _snapshot(run) == before


def test_a_checkpoint_that_is_not_a_file_is_refused_not_read(tmp_path, finished):
    src, _ = finished
    for name, make in (("fifo", os.mkfifo), ("loop", lambda p: os.symlink(p, p)),
                       ("deep", lambda p: Path(p).write_text("[" * 100_000 + "]" * 100_000))):
        run = tmp_path / name
        shutil.copytree(src, run)
        (run / "checkpoint.json").unlink()
        make(str(run / "checkpoint.json"))
        with pytest.raises(RunFolderError, match="checkpoint"):
            Evolution.resume(run)


@pytest.mark.e2e
def test_a_reformatted_config_is_the_same_run(tmp_path, finished):
    src, _ = finished
    run = tmp_path / "run"
    shutil.copytree(src, run)
    c = run / "config.toml"
    c.write_text("# my notes\n" + c.read_text().replace(" = ", "="))
    Evolution.resume(run).run()
    assert _files(run) == _files(src)


CANT_WALK = SMALL.replace("[trial]", '[weights]\nspeed = 1.0\n[trial]') + \
    "settle = 0.0\nramp = 0.0\n[metrics]\nfall_height = 0.5\n"


@pytest.mark.e2e
def test_a_run_that_fails_before_its_first_checkpoint_leaves_nothing(tmp_path, finished):
    """A refused --force puts the replaced run back; a refused new run leaves no folder."""
    src, _ = finished
    cfg = tmp_path / "cant.toml"
    cfg.write_text(CANT_WALK)
    run = tmp_path / "run"
    shutil.copytree(src, run)
    before = _snapshot(run)
    for args in (["--out", str(run), "--force"], ["--out", str(tmp_path / "new")]):
        res = subprocess.run([*CLI, "evolve", "--config", str(cfg), *args, "--no-progress"],
                             capture_output=True, text=True)
        assert res.returncode == 2 and "cannot walk" in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
    assert _snapshot(run) == before
    assert not (tmp_path / "new").exists()


def test_force_never_takes_a_folder_that_only_looks_like_a_run(tmp_path, finished):
    _, cfg = finished
    mine = tmp_path / "mine"
    mine.mkdir()
    for name in ("config.toml", "summary.json", "checkpoint.json", "notes.txt"):
        (mine / name).write_text("mine")
    before = _snapshot(mine)
    res = subprocess.run([*CLI, "evolve", "--config", str(cfg), "--out", str(mine), "--force",
                          "--no-progress"], capture_output=True, text=True)
    assert res.returncode == 2 and "is not a zmpgait run folder" in res.stderr
    assert _snapshot(mine) == before and not (mine / ".lock").exists()
    afile = tmp_path / "afile"
    afile.write_text("x")
    res = subprocess.run([*CLI, "evolve", "--config", str(cfg), "--out", str(afile),
                          "--no-progress"], capture_output=True, text=True)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "is a file" in res.stderr


def test_an_output_that_is_not_a_file_stops_the_resume_before_it_starts(tmp_path, finished):
    src, _ = finished
    run = tmp_path / "run"
    shutil.copytree(src, run)
    (run / "learning_curve.png").unlink()
    (run / "learning_curve.png").mkdir()
    before = _snapshot(run)
    with pytest.raises(RunFolderError, match=r"learning_curve\.png is not a regular file"):
        Evolution.resume(run)
    assert _snapshot(run) == before
