"""The sweep's SQLite store: resume after signals, concurrent writers, specification changes, damaged files, Dask.

Every sweep here is example 1 over 16 seeds, sampled mode, 0.5 s: a few ms a run once the loop is compiled.
The interrupted sweeps run in a subprocess (tests/sweep_helpers.py) slowed down by SWEEP_TEST_DELAY so that a
signal lands in the middle.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import sweep_helpers as SH

import hysfuzz as h
import hysfuzz.sweeps as SW
from hysfuzz.errors import OutputExistsError, ParameterError, StoreError
from hysfuzz.sweeps import core, runner
from hysfuzz.sweeps.store import store_path

HERE = Path(__file__).parent
ROOT = HERE.parent


@pytest.fixture(scope="module")
def reference():
    """The uninterrupted sweep."""
    return SW.sweep(SH.slow_build, SH.PARAMS, **SH.KW).table


def _done(store: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=5)
        try:
            return con.execute("SELECT count(*) FROM runs WHERE state = 'done'").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def _start(tmp: Path, *extra: str, delay: float = 0.08, out: str = "a.csv") -> subprocess.Popen:
    env = {**os.environ, "SWEEP_TEST_DELAY": str(delay), "PYTHONPATH": f"{ROOT}{os.pathsep}{HERE}"}
    return subprocess.Popen([sys.executable, str(HERE / "sweep_helpers.py"), str(tmp / "a.sqlite"),
                             str(tmp / out), *extra], env=env, stdout=subprocess.PIPE, text=True)


def _wait_done(store: Path, n: int, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while _done(store) < n:
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        assert time.monotonic() - t0 < timeout
        time.sleep(0.05)


def _resume_and_check(tmp: Path, reference, monkeypatch) -> None:
    store = tmp / "a.sqlite"
    before = _done(store)
    assert 0 < before < len(SH.PARAMS["seed"])
    calls = []
    real = runner._one
    monkeypatch.setattr(runner, "_one", lambda spec, i, p: calls.append(i) or real(spec, i, p))
    res = SW.sweep(SH.slow_build, SH.PARAMS, store=store, out=tmp / "a.csv", **SH.KW)
    assert len(calls) == len(set(calls)) == len(SH.PARAMS["seed"]) - before  # no run done twice
    tab = res.table
    assert list(tab["run"]) == list(range(16))  # no run lost
    np.testing.assert_array_equal(tab["mse"], reference["mse"])
    con = sqlite3.connect(store)
    assert con.execute("SELECT count(*), count(DISTINCT run) FROM runs WHERE state = 'done'").fetchone() == (16, 16)
    con.close()
    import pandas as pd

    exported = pd.read_csv(tmp / "a.csv")
    np.testing.assert_array_equal(exported["mse"], reference["mse"])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=["INT", "TERM", "KILL"])
def test_resume_after_a_signal_to_the_main_process(tmp_path, reference, monkeypatch, sig):
    proc = _start(tmp_path)
    _wait_done(tmp_path / "a.sqlite", 3, proc)
    proc.send_signal(sig)
    rc = proc.wait(60)
    assert rc != 0
    if sig == signal.SIGTERM:
        assert rc == 128 + signal.SIGTERM
    if sig != signal.SIGKILL:  # the interrupted writer exported what it had
        assert (tmp_path / "a.csv").exists()
    _resume_and_check(tmp_path, reference, monkeypatch)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _pids(proc: subprocess.Popen) -> tuple[int, list[int]]:
    workers = [int(x) for x in proc.stdout.readline().split()[1:]]
    main = int(proc.stdout.readline().split()[1])
    return main, workers


def test_sigkill_of_the_main_process_leaves_no_worker(tmp_path, reference, monkeypatch):
    proc = _start(tmp_path, "pool")
    main, workers = _pids(proc)
    assert main == proc.pid and len(workers) == 2 and all(map(_alive, workers))
    _wait_done(tmp_path / "a.sqlite", 3, proc)
    proc.kill()
    proc.wait(30)
    t0 = time.monotonic()
    while any(map(_alive, workers)) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    assert not any(map(_alive, workers))
    _resume_and_check(tmp_path, reference, monkeypatch)


def test_resume_after_sigkill_of_a_worker(tmp_path, reference, monkeypatch):
    proc = _start(tmp_path, "pool")
    _, workers = _pids(proc)
    _wait_done(tmp_path / "a.sqlite", 3, proc)
    os.kill(workers[0], signal.SIGKILL)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 3 and "a worker process died" in out and "run the same sweep again" in out
    _resume_and_check(tmp_path, reference, monkeypatch)


@pytest.mark.parametrize("k", [2, 4])
def test_concurrent_writers_share_one_store(tmp_path, reference, k):
    procs = [_start(tmp_path, delay=0.01, out=f"w{i}.csv") for i in range(k)]
    outs = [p.communicate(timeout=180)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    con = sqlite3.connect(tmp_path / "a.sqlite")
    assert con.execute("SELECT count(*), count(DISTINCT run), count(DISTINCT owner) FROM runs "
                       "WHERE state = 'done'").fetchone()[:2] == (16, 16)
    assert con.execute("SELECT count(*) FROM runs WHERE state != 'done'").fetchone()[0] == 0
    con.close()
    import pandas as pd

    for i in range(k):
        tab = pd.read_csv(tmp_path / f"w{i}.csv")
        assert list(tab["run"]) == list(range(16))
        np.testing.assert_array_equal(tab["mse"], reference["mse"])


def test_threads_as_writers(tmp_path, reference):
    from concurrent.futures import ThreadPoolExecutor

    store = tmp_path / "t.sqlite"
    with ThreadPoolExecutor(3) as ex:
        tabs = list(ex.map(lambda i: SW.sweep(SH.slow_build, SH.PARAMS, store=store, **SH.KW).table, range(3)))
    for tab in tabs:
        np.testing.assert_array_equal(tab["mse"], reference["mse"])


def test_a_claim_of_a_dead_writer_is_run_again(tmp_path, reference):
    store = tmp_path / "s.sqlite"
    SW.sweep(SH.slow_build, {"seed": list(range(16))}, store=store, **SH.KW)
    con = sqlite3.connect(store)
    with con:  # runs 3 and 5 claimed by a process that no longer exists, never finished
        con.execute("UPDATE runs SET state = 'claimed', owner = 'ghost:999999999:x', mse = NULL "
                    "WHERE run IN (3, 5)")
    con.close()
    res = SW.sweep(SH.slow_build, SH.PARAMS, store=store, **SH.KW)
    np.testing.assert_array_equal(res.table["mse"], reference["mse"])


# -- the specification ------------------------------------------------------------------------------------
BASE = dict(scenario="example1", parameters={"seed": [0, 1]}, mode="sampled", T=0.5)
CHANGES = {
    "scenario": dict(scenario="example2"),
    "controller": dict(controller="abc"),
    "mode": dict(mode="continuous"),
    "T": dict(T=0.4),
    "dt": dict(dt=2e-3),
    "substeps": dict(substeps=2),
    "rtol": dict(rtol=1e-6),
    "state_bound": dict(state_bound=1e6),
    "after": dict(after=0.2),
    "parameters": dict(parameters={"seed": [0, 2]}),
    "runs": dict(parameters={"seed": [0, 1, 2]}),
}


def _call(tmp: Path, **changes):
    kw = {**BASE, **changes}
    return SW.sweep(kw.pop("scenario"), kw.pop("parameters"), out=tmp / "s.csv", progress=False, **kw)


@pytest.mark.parametrize("field", list(CHANGES))
def test_resume_with_another_specification_is_refused(tmp_path, field):
    _call(tmp_path)
    with pytest.raises(ParameterError, match=rf"holds another sweep \(differs in: (.*; )?{field}\b"):
        _call(tmp_path, **CHANGES[field])


def test_the_draws_and_the_version_are_part_of_the_specification(tmp_path, monkeypatch):
    draws = dict(parameters={"plant.a": SW.uniform(0.5, 1.5)}, runs=2)
    _call(tmp_path, **draws)
    with pytest.raises(ParameterError, match="draw_seed"):
        _call(tmp_path, **draws, seed=3)
    with pytest.raises(ParameterError, match=r"parameters \(stored"):
        _call(tmp_path, parameters={"plant.a": SW.uniform(0.5, 1.6)}, runs=2)
    monkeypatch.setattr(core, "_version", lambda: "9.9.9")
    with pytest.raises(ParameterError, match="version"):
        _call(tmp_path, **draws)
    _call(tmp_path, **draws, force=True)  # force starts afresh


def test_the_cli_refuses_another_specification_in_one_line(tmp_path):
    from cli_helpers import invoke

    args = ["sweep", "example1", "--param", "seed", "--range", "0", "1", "--runs", "2", "--T", "0.5",
            "--mode", "sampled", "--out", str(tmp_path / "a.csv"), "--quiet"]
    assert invoke(args).exit_code == 0
    assert (tmp_path / "a.sweep.sqlite").exists()
    r = invoke([*args[:-3], "--T", "0.4", *args[-3:]])
    assert r.exit_code == 2
    err = r.stderr.strip()
    assert err.count("\n") == 0 and "holds another sweep" in err and "T (stored 0.5, now 0.4)" in err


# -- damaged and foreign files ------------------------------------------------------------------------------
def _foreign(p: Path) -> None:
    con = sqlite3.connect(p)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()


def _schema(version: str | None = None, drop: str | None = None):
    def make(p: Path) -> None:
        SW.sweep("example1", {"seed": [0]}, store=p, mode="sampled", T=0.5, progress=False)
        con = sqlite3.connect(p)
        if version:
            con.execute("UPDATE meta SET value = ? WHERE key = 'version'", (version,))
        if drop:
            con.execute(f"ALTER TABLE runs DROP COLUMN {drop}")
        con.commit()
        con.close()
    return make


def _truncated(p: Path) -> None:
    _schema()(p)
    raw = p.read_bytes()
    p.write_bytes(raw[:100] + b"\x13" * (len(raw) - 100))


DAMAGED = {
    "empty": (lambda p: p.write_bytes(b""), "empty (0 bytes)"),
    "garbage": (lambda p: p.write_bytes(os.urandom(4096)), "not SQLite"),
    "csv": (lambda p: p.write_text("run,seed,status\n0,0,ok\n"), "a text file (a CSV?)"),
    "foreign": (_foreign, "not a hysfuzz sweep store (no table meta"),
    "version": (_schema(version="99"), "schema version 99"),
    "columns": (_schema(drop="resolved"), "lacks the column(s) ['resolved']"),
    "corrupt": (_truncated, "damaged"),
}


@pytest.mark.parametrize("kind", list(DAMAGED))
def test_a_damaged_or_foreign_store_is_a_clear_error(tmp_path, kind):
    p = tmp_path / "x.sqlite"
    make, msg = DAMAGED[kind]
    make(p)
    raw = p.read_bytes()
    with pytest.raises(StoreError) as ei:
        SW.sweep("example1", {"seed": [0, 1]}, store=p, mode="sampled", T=0.5, progress=False)
    assert msg in str(ei.value) and "force=True" in str(ei.value)
    assert p.read_bytes() == raw  # never rewritten
    SW.sweep("example1", {"seed": [0, 1]}, store=p, mode="sampled", T=0.5, progress=False, force=True)


def test_an_old_csv_without_its_store_is_not_overwritten(tmp_path):
    out = tmp_path / "a.csv"
    out.write_text("run,seed,status\n0,0,ok\n")
    with pytest.raises(OutputExistsError, match="without its store"):
        SW.sweep("example1", {"seed": [0]}, out=out, mode="sampled", T=0.5, progress=False)
    assert out.read_text() == "run,seed,status\n0,0,ok\n"


def test_store_location_and_exports(tmp_path):
    assert store_path(tmp_path / "a.csv", None) == tmp_path / "a.sweep.sqlite"
    assert store_path(tmp_path / "a.csv", tmp_path / "s.db") == tmp_path / "s.db"
    assert store_path(None, None) is None
    res = SW.sweep("example1", {"seed": [0, 1]}, out=tmp_path / "a.csv", mode="sampled", T=0.5, progress=False)
    import pandas as pd

    csv = pd.read_csv(tmp_path / "a.csv")
    np.testing.assert_array_equal(csv["mse"], res.table["mse"])
    resolved = json.loads(csv["resolved"][1])
    # every argument of the builder, defaults included
    assert resolved["build"] == {"seed": 1, "a": 1.0, "u_max": 10.0} and resolved["sim"] == {"T": 0.5}
    assert resolved["controller"]["gamma1"] == 35.0 and len(resolved["z0"]) == 34
    con = sqlite3.connect(tmp_path / "a.sweep.sqlite")
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    spec = json.loads(con.execute("SELECT spec FROM sweep").fetchone()[0])
    assert spec["T"] == 0.5 and spec["mode"] == "sampled" and spec["controller"] == "iafc"
    con.close()
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        with pytest.raises(ParameterError, match="pyarrow"):
            SW.sweep("example1", {"seed": [0]}, out=tmp_path / "a.parquet", progress=False)
    else:
        SW.sweep("example1", {"seed": [0]}, out=tmp_path / "a.parquet", mode="sampled", T=0.5, progress=False)
        assert pd.read_parquet(tmp_path / "a.parquet")["run"].tolist() == [0]


# -- Dask -------------------------------------------------------------------------------------------------
def test_dask_local_cluster_into_the_store_equals_the_local_sweep(tmp_path):
    distributed = pytest.importorskip("distributed")
    params = {"plant.a": [0.7, 1.0, 1.3], "seed": [0, 1]}
    local = SW.sweep("example1", params, T=0.5, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster, distributed.Client(cluster) as client:
        res = SW.sweep("example1", params, T=0.5, progress=False, executor=client.get_executor(), chunk_size=2,
                       out=tmp_path / "d.csv")
        from cli_helpers import invoke

        r = invoke(["sweep", "example1", "--param", "plant.a", "--range", "0.7", "1.3", "--runs", "3", "--T",
                    "0.5", "--mode", "sampled", "--scheduler", cluster.scheduler_address, "--out",
                    str(tmp_path / "c.csv"), "--quiet"])
    np.testing.assert_allclose(res.table["mse"], local.table["mse"], rtol=1e-13)
    assert (res.table["status"] == "ok").all()
    con = sqlite3.connect(tmp_path / "d.sweep.sqlite")
    assert con.execute("SELECT count(*) FROM runs WHERE state = 'done'").fetchone()[0] == 6
    con.close()
    assert r.exit_code == 0, r.output
    import pandas as pd

    cli = pd.read_csv(tmp_path / "c.csv")
    direct = [h.simulate(h.examples.example1(a=a), mode="sampled", T=0.5).mse() for a in (0.7, 1.0, 1.3)]
    np.testing.assert_allclose(cli["mse"], direct, rtol=1e-10)


def test_an_unreachable_scheduler_is_one_line(tmp_path):
    pytest.importorskip("distributed")
    from cli_helpers import invoke

    r = invoke(["sweep", "example1", "--param", "seed", "--range", "0", "1", "--runs", "2", "--scheduler",
                "tcp://127.0.0.1:9", "--out", str(tmp_path / "a.csv")])
    assert r.exit_code == 2 and "nothing listens at 127.0.0.1:9" in r.stderr


# -- round three (#23): the store's integrity, its errors, waiting on other writers, its identity ------------------
import dataclasses  # noqa: E402
import socket  # noqa: E402

import casadi as ca  # noqa: E402
from cli_helpers import assert_cli_error  # noqa: E402

from hysfuzz.estimation import HighGainObserver  # noqa: E402
from hysfuzz.sweeps import store as store_mod  # noqa: E402

SEEDS = {"seed": [0, 1, 2, 3]}
FAST = dict(mode="sampled", T=0.5, progress=False)
CLI = ["sweep", "example1", "--param", "seed", "--range", "0", "3", "--runs", "4", "--T", "0.5", "--mode",
       "sampled", "--quiet"]


def _edit(store: Path, *sql: str) -> None:
    con = sqlite3.connect(store)
    with con:
        for q in sql:
            con.execute(q)
    con.close()


TAMPER = {
    "deleted": (["DELETE FROM runs WHERE run = 2"], "run 2 is missing"),
    "inserted": (["INSERT INTO runs (sweep_id, run, params, state, status, mse) SELECT sweep_id, 99, params, "
                  "'done', 'ok', 0.0 FROM runs WHERE run = 0"], "run 99 is not one of the specification's runs 0..3"),
    "params_changed": (["UPDATE runs SET params = '{\"seed\": 7}' WHERE run = 1"],
                       'run 1 has parameters {"seed": 7}, the specification {"seed": 1}'),
    "params_not_json": (["UPDATE runs SET params = '{not json' WHERE run = 3"], "run 3 has parameters '{not json', "
                        "which are not JSON"),
    "other_sweep": (["INSERT INTO runs (sweep_id, run, params) VALUES ('other', 0, '{}')"],
                    "run 0 belongs to another sweep"),
    "run_count": (["UPDATE sweep SET n_runs = 5"], "it records 5 runs, the specification has 4"),
    "done_without_status": (["UPDATE runs SET status = NULL WHERE run = 0"], "run 0 is done with status None"),
}


@pytest.mark.parametrize("case", list(TAMPER))
def test_a_store_whose_runs_are_not_its_specifications_is_refused(tmp_path, case):
    store = tmp_path / "a.sweep.sqlite"
    SW.sweep("example1", SEEDS, out=tmp_path / "a.csv", **FAST)
    sql, frag = TAMPER[case]
    _edit(store, *sql)
    (tmp_path / "a.csv").unlink()  # (kept, it would not be rewritten either)
    with pytest.raises(StoreError) as ei:
        SW.sweep("example1", SEEDS, out=tmp_path / "a.csv", **FAST)
    msg = str(ei.value)
    assert str(store) in msg and "does not match its specification" in msg and frag in msg, msg
    assert not (tmp_path / "a.csv").exists()  # nothing exported
    assert_cli_error([*CLI, "--out", str(tmp_path / "a.csv")], str(store), frag)
    SW.sweep("example1", SEEDS, out=tmp_path / "a.csv", force=True, **FAST)  # --force starts afresh


def test_a_store_edited_during_the_sweep_is_refused_at_the_export(tmp_path, monkeypatch):
    store = tmp_path / "a.sweep.sqlite"
    real = runner._one

    def one(spec, i, p):
        if i == 0:  # another hand deletes run 3 while run 0 runs
            _edit(store, "DELETE FROM runs WHERE run = 3")
        return real(spec, i, p)

    monkeypatch.setattr(runner, "_one", one)
    with pytest.raises(StoreError, match=rf"{store}.*does not match its specification \(run 3 is missing\)"):
        SW.sweep("example1", SEEDS, out=tmp_path / "a.csv", chunk_size=1, workers=1, processes=False, **FAST)
    assert not (tmp_path / "a.csv").exists()


# the sqlite3 errors, each made real: a read-only connection (the tests run as root, which writes any file, so
# the store is opened through SQLite's mode=ro), or a connection whose statements fail as SQLite's do
def _connect_patch(monkeypatch, store: Path, *, uri: str | None = None, fail_on: str | None = None,
                   error: str = "") -> None:
    real = sqlite3.connect

    class Failing(sqlite3.Connection):
        def execute(self, sql, *a):
            if fail_on is not None and fail_on in sql:
                raise sqlite3.OperationalError(error)
            return super().execute(sql, *a)

    def connect(path, *a, **kw):
        if str(path) != str(store):
            return real(path, *a, **kw)
        if uri is not None:
            return real(f"file:{store}?{uri}", *a, uri=True, **kw)
        return real(path, *a, factory=Failing, **kw)

    monkeypatch.setattr(sqlite3, "connect", connect)


def _locked(monkeypatch, store: Path) -> None:
    monkeypatch.setattr(store_mod, "BUSY_S", 0.2, raising=False)
    con = sqlite3.connect(store, isolation_level=None)
    con.execute("BEGIN EXCLUSIVE")  # another process's write lock, held for the whole test
    monkeypatch.setattr(sys.modules[__name__], "_HOLD", con, raising=False)


SQLITE = {
    "read_only": (lambda mp, s: _connect_patch(mp, s, uri="mode=ro"), "cannot be written (read-only"),
    "disk_full": (lambda mp, s: _connect_patch(mp, s, fail_on="SET state = 'done'",
                                               error="database or disk is full"), "the disk is full"),
    "disk_io": (lambda mp, s: _connect_patch(mp, s, fail_on="busy_timeout", error="disk I/O error"),
                "disk I/O error"),
    "locked": (_locked, "is locked by another process"),
    "missing_table": (lambda mp, s: _edit(s, "DROP TABLE owners"), "lacks the column(s)"),
    "garbage": (lambda mp, s: s.write_bytes(b"SQLite format 3\x00" + os.urandom(8192)), "damaged"),
}


@pytest.mark.parametrize("case", list(SQLITE))
def test_an_sqlite_error_is_one_line_naming_the_store(tmp_path, monkeypatch, case):
    store = tmp_path / "a.sweep.sqlite"
    SW.sweep("example1", SEEDS, out=tmp_path / "a.csv", **FAST)
    _edit(store, "UPDATE runs SET state = 'todo', status = NULL, mse = NULL WHERE run >= 2")  # two runs to do
    make, frag = SQLITE[case]
    make(monkeypatch, store)
    try:
        line = assert_cli_error([*CLI, "--out", str(tmp_path / "a.csv")], str(store), frag)
    finally:
        held = getattr(sys.modules[__name__], "_HOLD", None)
        if held is not None:
            held.close()
    assert "sqlite3" in line or case in ("missing_table", "garbage")


def test_a_full_disk_during_the_sweep_keeps_what_was_written(tmp_path, monkeypatch):
    # the store is another sweep's of 4 runs; the disk fills when the first result is written
    store = tmp_path / "a.sweep.sqlite"
    _connect_patch(monkeypatch, store, fail_on="SET state = 'done'", error="database or disk is full")
    with pytest.raises(StoreError, match=rf"sweep store {store} cannot be written: the disk is full"):
        SW.sweep("example1", SEEDS, out=tmp_path / "a.csv", **FAST)
    monkeypatch.undo()
    con = sqlite3.connect(store)
    assert con.execute("SELECT count(*) FROM runs WHERE state != 'todo'").fetchone()[0] == 0  # claims released
    con.close()


def _claim_for(store: Path, runs: tuple[int, ...], host: str, pid: int, heartbeat: float) -> None:
    """Runs of a finished store made claimed (unfinished) by the writer ``host:pid``."""
    owner = f"{host}:{pid}:test"
    _edit(store, f"INSERT INTO owners VALUES ('{owner}', '{host}', {pid}, {heartbeat!r})",
          f"UPDATE runs SET state = 'claimed', owner = '{owner}', status = NULL, mse = NULL "
          f"WHERE run IN ({', '.join(map(str, runs))})")


def test_a_resume_under_quiet_says_once_that_it_waits_for_a_live_writer(tmp_path):
    out = tmp_path / "a.csv"
    store = tmp_path / "a.sweep.sqlite"
    SW.sweep("example1", SEEDS, out=out, **FAST)
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        _claim_for(store, (1, 3), socket.gethostname(), sleeper.pid, time.time())
        env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{HERE}"}
        proc = subprocess.Popen([sys.executable, "-m", "hysfuzz", *CLI, "--out", str(out)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = proc.stderr.readline()  # blocks until the sweep says it waits
        assert line.startswith(f"sweep: waiting for another writer of {store}: 2 run(s) claimed by pid "
                               f"{sleeper.pid} on {socket.gethostname()}, until it exits"), line
    finally:
        sleeper.kill()
        sleeper.wait()
    stdout, rest = proc.communicate(timeout=120)
    assert proc.returncode == 0, rest
    assert "waiting" not in rest  # said once
    assert stdout.startswith("4 runs (4 ok, 0 failed)")


def test_a_wait_for_a_writer_of_another_host_names_its_lease_end(tmp_path, capsys):
    store = tmp_path / "a.sweep.sqlite"
    ref = SW.sweep("example1", SEEDS, out=tmp_path / "a.csv", **FAST).table
    heartbeat = time.time() - store_mod.LEASE_S + 0.5  # its lease ends in half a second
    _claim_for(store, (2,), "elsewhere", 4242, heartbeat)
    res = SW.sweep("example1", SEEDS, out=tmp_path / "a.csv", **FAST)  # progress=False: still said
    end = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(heartbeat + store_mod.LEASE_S))
    err = capsys.readouterr().err
    assert err.count("waiting") == 1
    assert (f"sweep: waiting for another writer of {store}: 1 run(s) claimed by pid 4242 on elsewhere, until its "
            f"lease ends at {end} unless it writes again") in err
    np.testing.assert_array_equal(res.table["mse"], ref["mse"])  # run 2 run again once the lease lapsed


# -- the identity of a store: every field of the specification, each alone -------------------------------------
def _spec_of(store: Path) -> dict:
    con = sqlite3.connect(store)
    try:
        return json.loads(con.execute("SELECT spec FROM sweep").fetchone()[0])
    finally:
        con.close()


#: a change of each field of the specification alone (the others kept where the field allows): (base, changed)
GRID = dict(scenario="example1", parameters={"iafc.gamma1": [30.0, 35.0]}, mode="sampled", T=0.5)
SIM_CHANGES = {"tau": 2e-3, "tau_s": 5e-3, "atol": 1e-9, "max_num_steps": 1000, "max_step": 0.01, "chunk": 500,
               "sign_eps": 1e-6, "integrator": "cvodes"}
FIELD_CHANGES = {
    **{k: (BASE, v) for k, v in CHANGES.items()},
    **{k: (BASE, {k: v}) for k, v in SIM_CHANGES.items()},
    "scenario_kind": (GRID, dict(scenario=h.examples.example1())),  # the same scenario, given as an object
    "scenario_fingerprint": (BASE, dict(scenario=lambda p: None)),  # see test_each_field_of_the_scenario...
    "draw_seed": ({**BASE, "parameters": {"seed": SW.integers(0, 100)}, "runs": 2}, dict(seed=5)),
    "plan": ({**BASE, "parameters": [{"seed": 0}, {"seed": 1}]}, dict(parameters=[{"seed": 1}, {"seed": 0}])),
    "version": (BASE, "version"),
}


def test_every_field_of_the_specification_has_a_resume_test(tmp_path):
    _call(tmp_path)
    assert set(_spec_of(tmp_path / "s.sweep.sqlite")) == set(FIELD_CHANGES)


@pytest.mark.parametrize("field", sorted(set(FIELD_CHANGES) - {"scenario_fingerprint"}))
def test_a_store_refuses_a_resume_that_changes_one_field(tmp_path, monkeypatch, field):
    base, change = FIELD_CHANGES[field]
    _call(tmp_path, **base)
    if change == "version":
        monkeypatch.setattr(core, "_version", lambda: "9.9.9")
        change = {}
    stored = _spec_of(tmp_path / "s.sweep.sqlite")
    with pytest.raises(ParameterError, match=rf"holds another sweep \(differs in: (.*; )?{field}\b"):
        _call(tmp_path, **{**base, **change})
    assert _spec_of(tmp_path / "s.sweep.sqlite") == stored


class _Changed:
    """``build(params)``: example 1 with one field of its Scenario replaced (the same label for every field); for
    the output-feedback fields, example 1 measuring y (noise 1e-4, high-gain observer) with its sensor or observer
    replaced."""

    def __init__(self, field: str | None = None, feedback: bool = False) -> None:
        self.field = field
        self.feedback = feedback or field in _FEEDBACK

    def __call__(self, p: dict) -> h.Scenario:
        sc = h.examples.example1(seed=p["seed"])
        if self.feedback:
            sc = sc.output_feedback(noise=1e-4, observer="high-gain")
        if self.field is None:
            return sc
        return sc.replace(**{self.field: _scenario_change(sc, self.field)})


def _scenario_change(sc: h.Scenario, field: str):
    return {
        "name": "renamed",
        "plant": h.examples.example1(a=1.25).plant,
        "reference": h.Reference(lambda t: 0.4 * ca.sin(t), name=sc.reference.name),
        "x0": [float(sc.x0[0]) + 0.05, float(sc.x0[1])],
        "controllers": {**sc.controllers, "iafc": sc.controller("iafc").replace(gamma1=36.0)},
        "T": sc.T + 1.0,  # the sweep's T is 0.5 either way: only the Scenario's own T differs
        "u0": 0.1,
        "omega0": 0.1,
        "paper": {**sc.paper, "note": "changed"},
        "description": sc.description + " (changed)",
        "u_max": 7.5,
        "du_max": 1e3,
        "adaptation_when_saturated": "freeze",
        "check_gain_sign": not sc.check_gain_sign,
        "sensor": h.Sensor(noise_std=2e-4),
        "observer": HighGainObserver(2, eps=0.004),
    }[field]


#: the output-feedback fields of the Scenario: their identity cases start from a scenario that has them
_FEEDBACK = {"sensor", "observer"}


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(h.Scenario)])
def test_each_field_of_the_scenario_is_part_of_the_stores_identity(tmp_path, field):
    sc = h.examples.example1()
    if field in _FEEDBACK:  # a store made with one sensor (observer) refuses a resume with another
        sc = sc.output_feedback(noise=1e-4, observer="high-gain")
    new = _scenario_change(sc, field)
    if field == "x0":
        assert not np.array_equal(new, sc.x0)
    elif isinstance(new, (str, float, bool, dict)) or field in _FEEDBACK:
        assert new != getattr(sc, field)
    kw = dict(mode="sampled", T=0.5, progress=False, store=tmp_path / "s.sqlite")
    SW.sweep(_Changed(feedback=field in _FEEDBACK), {"seed": [0, 1]}, **kw)
    with pytest.raises(ParameterError, match=r"holds another sweep \(differs in: (.*; )?scenario_fingerprint\b"):
        SW.sweep(_Changed(field), {"seed": [0, 1]}, **kw)
    SW.sweep(_Changed(feedback=field in _FEEDBACK), {"seed": [0, 1]}, **kw)  # the same sweep again: resumed


class _WithSensor:
    """``build(params)``: example 1 measuring y through ``Sensor(noise_std=1e-4, **sensor)`` (one label for all)."""

    def __init__(self, **sensor) -> None:
        self.sensor = sensor

    def __call__(self, p: dict) -> h.Scenario:
        sc = h.examples.example1(seed=p["seed"]).output_feedback(noise=1e-4, observer="high-gain")
        return sc.replace(sensor=h.Sensor(noise_std=1e-4, **self.sensor))


@pytest.mark.parametrize("change", [dict(seed=1), dict(delay=1), dict(quantum=1e-4)])
def test_a_store_made_with_one_sensor_refuses_a_resume_with_another(tmp_path, change):
    """Each argument of the sensor alone, the noise seed too (it changes only the loop's initial state)."""
    kw = dict(mode="sampled", T=0.5, progress=False, store=tmp_path / "s.sqlite")
    SW.sweep(_WithSensor(), {"seed": [0]}, **kw)
    with pytest.raises(ParameterError, match=r"holds another sweep \(differs in: scenario_fingerprint\b"):
        SW.sweep(_WithSensor(**change), {"seed": [0]}, **kw)
    SW.sweep(_WithSensor(), {"seed": [0]}, **kw)  # the same sweep again: resumed
