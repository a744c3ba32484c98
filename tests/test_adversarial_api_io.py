"""Adversarial tests of the writing and sizing parts of the Python API: simulate's size limit,
SimulationResult.save/load on bad paths and damaged files, strict JSON helpers, stale-file cleaning."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from adversarial_helpers import dead_pid, strict_json

import hysfuzz
from hysfuzz import _preflight, examples
from hysfuzz._io import atomic_write, dumps
from hysfuzz.errors import OutputError, ParameterError
from hysfuzz.simulation import SimulationResult


@pytest.fixture(scope="module")
def result():
    return hysfuzz.simulate(examples.example1(), "iafc", mode="sampled", T=0.05)


@pytest.mark.parametrize("kw, frag", [
    (dict(T=1e300), "T=1e+300"), (dict(dt=1e-300), "dt=1e-300"), (dict(T=1e9), "1e+08 samples"),
    (dict(T=2e5, dt=2e-3), "1e+08 samples"),
])
def test_simulate_refuses_huge_sizes(kw, frag):
    with pytest.raises(ParameterError, match="T/dt") as ei:
        hysfuzz.simulate(examples.example1(), "iafc", mode="sampled", **kw)
    assert frag in str(ei.value)


def test_size_limits_from_their_definitions():
    # 1e8 samples: exactly the limit passes the sample count, bytes = samples x signals x 8
    assert _preflight.check_samples(1.0, 1e-3, 10) == 1001
    with pytest.raises(ParameterError, match="GiB"):
        _preflight.check_samples(1.0, 1e-7, 1000)  # 1e7 + 1 samples x 1000 x 8 B = 80 GB > 4 GiB
    assert _preflight.check_samples(1.0, 1e-7, 50) == 10**7 + 1  # 4.0e9 B < 4 GiB = 4.29e9 B
    with pytest.raises(ParameterError, match="at most"):
        _preflight.check_runs(_preflight.MAX_RUNS + 1)
    assert _preflight.check_runs(_preflight.MAX_RUNS) == _preflight.MAX_RUNS


def test_save_into_a_folder_is_an_error(result, tmp_path):
    with pytest.raises(OutputError, match="is a folder where a file goes"):
        result.save(tmp_path)
    assert list(tmp_path.iterdir()) == [] and not tmp_path.with_suffix(".npz").exists()


@pytest.mark.parametrize("damage", ["truncated", "text", "foreign", "folder", "missing"])
def test_load_of_a_damaged_file(result, tmp_path, damage):
    p = result.save(tmp_path / "r.npz")
    if damage == "truncated":
        p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    elif damage == "text":
        p.write_text("not an archive")
    elif damage == "foreign":
        np.savez(p, a=np.zeros(3))
    elif damage == "folder":
        p = tmp_path
    else:
        p = tmp_path / "nope.npz"
    with pytest.raises(ParameterError) as ei:
        SimulationResult.load(p)
    msg = str(ei.value)
    assert str(p) in msg
    assert ("save" in msg) and ("damaged" in msg or "must be a result file" in msg)


def test_strict_json_helper():
    text = dumps({"a": float("nan"), "b": [np.float64("inf"), 1.0], "c": np.int64(3)})
    assert strict_json(text) == {"a": None, "b": [None, 1.0], "c": 3}
    with pytest.raises(AssertionError, match="NaN"):  # the checker itself fails on a bare NaN
        strict_json(json.dumps({"a": float("nan")}))


def test_stale_temp_files_are_removed_by_the_next_write(tmp_path):
    dead = tmp_path / f".hysfuzz-tmp-{dead_pid()}-x.txt.abcd.tmp"
    dead.write_text("half")
    live = tmp_path / f".hysfuzz-tmp-{os.getpid()}-y.txt.abcd.tmp"
    live.write_text("mine")
    other = tmp_path / ".hidden-of-the-user"
    other.write_text("keep")
    atomic_write(tmp_path / "x.txt", lambda fh: fh.write(b"ok"))
    assert (tmp_path / "x.txt").read_bytes() == b"ok"
    assert not dead.exists() and live.exists() and other.exists()


def test_atomic_write_failure_leaves_nothing(tmp_path):
    def boom(fh):
        fh.write(b"half")
        raise OSError(28, os.strerror(28))

    with pytest.raises(OutputError, match="No space left on device"):
        atomic_write(tmp_path / "x.bin", boom)
    assert list(tmp_path.iterdir()) == []
