"""Adversarial tests of ``hysfuzz sweep``: targets and sizes checked before the first run, one-line OS errors."""

from __future__ import annotations

import errno
import os

import pytest
from adversarial_helpers import deny_write, fail_replace, listing, one_line_error

import hysfuzz.sweeps.core as sweep_core
from hysfuzz import sweep
from hysfuzz.errors import ParameterError

SWEEP = ["sweep", "example1", "--param", "plant.a", "--range", "0.9", "1.1", "--runs", "2", "--T", "0.1",
         "--quiet"]


@pytest.fixture
def no_runs(monkeypatch):
    monkeypatch.setattr(sweep_core, "_run_chunk", lambda *a, **k: pytest.fail("ran before the check"))


@pytest.mark.parametrize("case", ["runs", "T", "plot_ext", "plot_ro", "plot_dir", "out_dir", "out_under_file",
                                  "out_dangling", "out_loop"])
def test_refused_before_any_run(tmp_path, monkeypatch, no_runs, case):
    (tmp_path / "f").write_text("x")
    args = [*SWEEP, "--out", str(tmp_path / "a.csv")]
    extra: list[str] = []
    if case == "runs":
        args[args.index("--runs") + 1] = "99999999999"
        frag = "--runs must be at most"
    elif case == "T":
        args[args.index("--T") + 1] = "1e9"
        frag = "T/dt"
    elif case == "plot_ext":
        extra = ["--plot", str(tmp_path / "a.xyz")]
        frag = "--plot must end in one of"
    elif case == "plot_ro":
        (tmp_path / "ro").mkdir()
        deny_write(monkeypatch, tmp_path / "ro")
        extra = ["--plot", str(tmp_path / "ro" / "a.png")]
        frag = os.strerror(errno.EACCES)
    elif case == "plot_dir":
        (tmp_path / "d.png").mkdir()
        extra = ["--plot", str(tmp_path / "d.png")]
        frag = "is a folder where a file goes"
    elif case == "out_dir":
        (tmp_path / "d.csv").mkdir()
        args[-1] = str(tmp_path / "d.csv")
        frag = "is a folder where a file goes"
    elif case == "out_under_file":
        args[-1] = str(tmp_path / "f" / "a.csv")
        frag = "is a file"
    elif case == "out_dangling":
        (tmp_path / "l.csv").symlink_to(tmp_path / "nowhere" / "x.csv")
        args[-1] = str(tmp_path / "l.csv")
        frag = "dangling symlink"
    else:
        (tmp_path / "a").symlink_to(tmp_path / "b")
        (tmp_path / "b").symlink_to(tmp_path / "a")
        args[-1] = str(tmp_path / "a" / "x.csv")
        frag = "symlink loop"
    before = listing(tmp_path)
    one_line_error([*args, *extra], frag)
    assert listing(tmp_path) == before


def test_api_refuses_huge_sizes_before_any_run(no_runs):
    from hysfuzz.sweeps import uniform

    with pytest.raises(ParameterError, match="runs must be at most"):
        sweep("example1", {"plant.a": uniform(0.9, 1.1)}, runs=10**12)
    with pytest.raises(ParameterError, match="grid's runs must be at most"):
        sweep("example1", {"plant.a": range(10**4), "plant.b": range(10**4)})
    with pytest.raises(ParameterError, match="T/dt"):
        sweep("example1", {"plant.a": [1.0]}, T=1e300)


def test_plot_write_fails_on_a_full_disk(tmp_path, monkeypatch):
    fail_replace(monkeypatch, errno.ENOSPC, when=lambda src, dst: str(dst).endswith(".png"))
    one_line_error([*SWEEP, "--out", str(tmp_path / "a.csv"), "--plot", str(tmp_path / "a.png")],
                   "a.png", os.strerror(errno.ENOSPC))
    assert listing(tmp_path) == ["a.csv"]  # the table is kept (it is resumable); no plot, no temp file
