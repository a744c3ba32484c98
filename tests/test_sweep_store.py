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
    assert store_path(tmp_path / "a.sqlite", None) == tmp_path / "a.sqlite"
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
    assert r.exit_code == 2 and "cannot reach the Dask scheduler" in r.stderr
