"""Run folders that nothing corrupts: one writer, checked resumes, worker deaths
survived, no orphans (real processes, real SIGKILLs)."""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.base.test_readers import JSONISH
from tests.evolution.test_evolve import SMALL
from zmpgait.errors import ZmpgaitError
from zmpgait.evolution.config import load_config
from zmpgait.evolution.run import Evolution, RunFolderError, RunLock

LONG = re.sub(r"(?m)^generations = \d+$", "generations = 400", SMALL)
assert LONG != SMALL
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


# -- the readers of a run folder: zmpgait runs, the lock, checkpoints, logs ------------

def _fake_run(d: Path, gens: bytes = b'{"generation": 1, "best": 5.0}\n') -> Path:
    """A stopped run folder as ``zmpgait runs`` reads it (no evolution behind it)."""
    d.mkdir(parents=True)
    (d / "config.toml").write_text('[run]\ngenome = "zmp"\nseed = 1\n[ga]\npopulation = 8\n'
                                   "generations = 4\n")
    (d / "individuals.jsonl").write_text("")
    (d / "generations.jsonl").write_bytes(gens)
    return d


def test_one_unreadable_run_folder_does_not_hide_the_others(tmp_path):
    from typer.testing import CliRunner

    from tests.base.test_readers import within
    from zmpgait.cli import app
    from zmpgait.evolution.runs import find_runs

    _fake_run(tmp_path / "a-ok")
    bad = {"b-array": (b'{"generation": 0}\n[1, 2]\n',
                       "generations.jsonl line 2 holds an array, not a JSON object"),
           "c-null": (b"null\n", "generations.jsonl line 1 holds null"),
           "d-string": (b'"x"\n{"generation": 1}\n', "line 1 holds a string")}
    for name, (data, _) in bad.items():
        _fake_run(tmp_path / name, data)
    fifo = _fake_run(tmp_path / "e-fifo")
    os.mkfifo(fifo / "summary.json")
    bad["e-fifo"] = (None, "summary.json is not a regular file (a FIFO)")
    odd = _fake_run(tmp_path / "f-odd", b'{"generation": "x", "best": "high"}\n')
    (odd / "config.toml").write_text('run = 5\n[ga]\npopulation = "many"\n')
    found = within(lambda: find_runs(tmp_path), fifo / "summary.json")
    assert [r.path.name for r in found] == ["a-ok", *bad, "f-odd"]
    assert [r.status for r in found] == ["stopped", *["unreadable"] * len(bad), "stopped"]
    for r, (_, words) in zip(found[1:], bad.values(), strict=False):
        assert words in r.error and "\n" not in r.error, r.error
    res = CliRunner().invoke(app, ["runs", str(tmp_path)])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert len(lines) == 1 + len(found)
    assert "1/4" in lines[1] and "stopped: resume it" in lines[1]
    assert "unreadable:" in lines[2] and "line 2 holds an array" in lines[2]
    assert " many " in lines[-1] and " high " in lines[-1]  # wrong kinds shown as written
    listed = json.loads(CliRunner().invoke(app, ["runs", str(tmp_path), "--json"]).output)
    assert [r["status"] for r in listed["runs"]] == [r.status for r in found]


def test_a_run_folder_is_running_while_a_live_process_holds_its_lock(tmp_path):
    from zmpgait.evolution.runs import format_runs, read_run

    run = _fake_run(tmp_path / "r")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from pathlib import Path; from zmpgait.evolution."
         "runfolder import RunLock; lock = RunLock(Path(sys.argv[1])); print('held', "
         "flush=True); sys.stdin.read()", str(run)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        info = read_run(run)
        assert info.status == "running" and info.lock_holder == str(holder.pid)
        assert f"running (process {holder.pid})" in format_runs([info], tmp_path)
    finally:
        holder.kill()
        holder.wait()
    # the killed process's PID is still in .lock, but nobody holds the lock
    assert (run / ".lock").read_text().strip() == str(holder.pid)
    assert read_run(run).status == "stopped" and read_run(run).lock_holder is None
    # a live process's PID in .lock without the lock (a PID reused) is no run either
    (run / ".lock").write_text(f"{os.getpid()}\n")
    assert read_run(run).status == "stopped"
    (run / ".lock").unlink()
    os.mkfifo(run / ".lock")
    assert read_run(run).status == "stopped"


def test_a_live_evolution_is_listed_as_running(tmp_path):
    """The lock as a real run holds it (the other tests of this file kill such runs)."""
    from zmpgait.evolution.runs import lock_holder, read_run

    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG)
    run = tmp_path / "run"
    proc = _start(cfg, run)
    try:
        assert _wait(lambda: lock_holder(run) == str(proc.pid)
                     and (run / "generations.jsonl").exists())
        info = read_run(run)
        assert info.status == "running" and info.lock_holder == str(proc.pid)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert read_run(run).status == "stopped"


def test_log_records_of_any_shape_are_counted_or_refused_on_one_line(tmp_path):
    from zmpgait.evolution.runfolder import _count_invalid

    log = tmp_path / "individuals.jsonl"
    log.write_text("\n".join(json.dumps(r) for r in (
        {"valid": False, "reason": "fell at 1.2 s"}, {"valid": False, "reason": None},
        {"valid": False}, {"valid": True, "reason": None}, {"reason": "fell"},
        {"valid": 0, "reason": 7}, {"valid": False, "reason": ["infeasible"]})) + "\n")
    assert _count_invalid(log) == {"fell": 1, "other": 3}
    log.write_text('{"valid": false, "reason": "fell"}\n[1]\n')
    with pytest.raises(RunFolderError, match=r"individuals\.jsonl line 2 holds an array"):
        _count_invalid(log)


def _pad(line: str, rec: dict) -> str:
    new = json.dumps(rec)
    assert len(new) <= len(line)
    return new + " " * (len(line) - len(new))


def test_a_version_1_checkpoint_with_null_or_missing_reasons_resumes_to_the_end(tmp_path,
                                                                               finished):
    """Such a checkpoint does not vouch for its logs: the end of the run reads
    records of any shape (the summary is gone, so the resume writes it again;
    without the stability check, which a version-1 checkpoint's run need not redo)."""
    src, _ = finished
    run = tmp_path / "run"
    shutil.copytree(src, run)
    (run / "summary.json").unlink()
    c = run / "config.toml"
    c.write_text(c.read_text().replace("check = true", "check = false"))
    ck = json.loads((run / "checkpoint.json").read_text())
    for key in ("individuals_sha256", "generations_sha256", "config_toml"):
        del ck[key]
    ck["version"] = 1
    (run / "checkpoint.json").write_text(json.dumps(ck))
    log = run / "individuals.jsonl"
    lines = log.read_text().split("\n")
    a, b = json.loads(lines[1]), json.loads(lines[2])
    a.update(valid=False, reason=None, genes={})
    b.update(valid=False, genes={})
    del b["reason"]
    lines[1], lines[2] = _pad(lines[1], a), _pad(lines[2], b)
    log.write_text("\n".join(lines))
    before = json.loads((src / "summary.json").read_text())["invalid_trials"]
    Evolution.resume(run, evaluator="serial").run()
    after = json.loads((run / "summary.json").read_text())["invalid_trials"]
    assert after == {**before, "other": before.get("other", 0) + 2}


@st.composite
def _checkpoint_edit(draw, state: dict) -> bytes:
    """The bytes of ``state`` with one field (top level or the GA's) replaced by
    any JSON value or removed, or any byte string."""
    if draw(st.booleans()):
        return draw(st.binary(max_size=200))
    state = json.loads(json.dumps(state))
    node = state["ga"] if draw(st.booleans()) else state
    key = draw(st.sampled_from(sorted(node)))
    if draw(st.booleans()):
        del node[key]
    else:
        node[key] = draw(JSONISH)
    return json.dumps(state).encode()


@settings(max_examples=30, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_bytes_as_a_checkpoint_are_refused_on_one_line_or_resumed(tmp_path, finished,
                                                                      data):
    src, _ = finished
    state = json.loads((src / "checkpoint.json").read_text())
    run = tmp_path / "run"
    shutil.rmtree(run, ignore_errors=True)
    shutil.copytree(src, run)
    (run / "checkpoint.json").write_bytes(data.draw(_checkpoint_edit(state)))
    try:
        ev = Evolution.resume(run)
    except ZmpgaitError as exc:
        assert "\n" not in str(exc) and "checkpoint.json" in str(exc), str(exc)
    else:
        ev.lock.release()


def test_runs_set_aside_by_force_are_not_listed_as_runs(tmp_path):
    """A run `--force` put aside (its folder inside the new run) is not a run of its own."""
    from zmpgait.evolution.runs import find_runs
    from zmpgait.io.safefs import SET_ASIDE_PREFIX

    for folder in (tmp_path / "run", tmp_path / "run" / f"{SET_ASIDE_PREFIX}1a2b"):
        folder.mkdir(parents=True)
        (folder / "config.toml").write_text('[run]\ngenome = "zmp"\n')
        (folder / "generations.jsonl").write_text("")
    assert [r.path for r in find_runs(tmp_path)] == [tmp_path / "run"]


def test_a_pool_stuck_on_a_dead_workers_cut_message_is_made_to_break():
    """A worker killed while it writes its result leaves the pool's reader waiting for
    the rest of the message forever (a plan is more than a pipe holds): unstick feeds
    the rest, the pool breaks, and the evaluator's usual restart takes over."""
    import multiprocessing as mp
    import struct
    import time
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    from zmpgait.evolution.process import unstick

    pool = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"))
    try:
        job = pool.submit(time.sleep, 60)
        while not pool._processes:
            time.sleep(0.05)
        # a message cut short: its header promises 100000 bytes, 10 come
        os.write(pool._result_queue._writer.fileno(), struct.pack("!i", 100_000) + bytes(10))
        time.sleep(0.5)
        for proc in list(pool._processes.values()):
            proc.kill()
        time.sleep(1.5)
        assert not job.done()  # stuck: the worker is dead and nothing says so
        unstick(pool)
        with pytest.raises(BrokenProcessPool):
            job.result(timeout=30)
    finally:
        pool.shutdown(wait=True)


def test_runs_and_errors_show_a_files_control_characters_escaped(finished, tmp_path):
    from typer.testing import CliRunner

    from zmpgait.cli import app
    from zmpgait.errors import shown

    run = tmp_path / "root" / "run"
    shutil.copytree(finished[0], run)
    s = json.loads((run / "summary.json").read_text())
    s["provenance"]["utc_time"] = "2026\x1b]0;pwned\x07\x1b[2J\u202e"
    (run / "summary.json").write_text(json.dumps(s))
    cfg = (run / "config.toml").read_text()
    (run / "config.toml").write_text(cfg.replace('genome = "zmp"', 'genome = "zmp\\u001b[31m"'))
    res = CliRunner().invoke(app, ["runs", str(tmp_path / "root")])
    assert "\x1b" not in res.output and "\x07" not in res.output and "\u202e" not in res.output
    assert res.exit_code in (0, 2), res.output
    bad = tmp_path / "bad\x1b[2J.toml"
    bad.write_text("[run]\nseed = -1\n")
    res = CliRunner().invoke(app, ["evolve", "--config", str(bad), "--out",
                                   str(tmp_path / "o")])
    assert res.exit_code == 2 and "\x1b" not in res.output and "bad\\x1b[2J.toml" in res.output
    assert shown("a\tb\nc\r\x7f") == "a\tb\nc\\x0d\\x7f"
