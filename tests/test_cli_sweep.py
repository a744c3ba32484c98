"""The `hysfuzz sweep` verb: table, summary, plot, and the no-overwrite rule."""

from __future__ import annotations

import csv

import numpy as np
from click.testing import CliRunner

import hysfuzz as h
from hysfuzz.cli import main


def test_sweep_verb_writes_table_and_plot(tmp_path):
    out, png = tmp_path / "a.csv", tmp_path / "a.png"
    args = ["sweep", "example1", "--param", "plant.a", "--range", "0.5", "1.5", "--runs", "3", "--T", "1",
            "--out", str(out), "--plot", str(png), "--quiet"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert "3 runs (3 ok, 0 failed)" in r.output
    rows = list(csv.DictReader(out.open()))
    assert [float(x["plant.a"]) for x in rows] == [0.5, 1.0, 1.5]
    direct = h.simulate(h.examples.example1(a=1.0), T=1.0).mse()  # the default mode is run's: continuous
    assert np.isclose(float(rows[1]["mse"]), direct, rtol=1e-10)
    assert (tmp_path / "a.sweep.sqlite").exists()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = CliRunner().invoke(main, args)
    assert again.exit_code == 2 and "exists" in again.output


def test_sweep_verb_bad_parameter(tmp_path):
    r = CliRunner().invoke(main, ["sweep", "example1", "--param", "seed", "--range", "-3", "-1", "--runs", "2",
                                  "--out", str(tmp_path / "s.csv")])
    assert r.exit_code == 2 and "seed" in r.output


def test_sweep_verb_controller_option_and_help():
    r = CliRunner().invoke(main, ["sweep", "--help"])
    assert r.exit_code == 0
    import click

    cmd = main.commands["sweep"]
    assert all(p.help for p in cmd.params if isinstance(p, click.Option)), "every option has a help text"
    assert "continuous" in r.output and "same default as `hysfuzz run`" in " ".join(r.output.split())
    run_mode = next(p for p in main.commands["run"].params if p.name == "mode").default
    assert next(p for p in cmd.params if p.name == "mode").default == run_mode


def test_sweep_verb_abc_c_reaches_the_run(tmp_path):
    out = tmp_path / "c.csv"
    r = CliRunner().invoke(main, ["sweep", "example1", "--param", "abc.c", "--range", "5", "30", "--runs", "2",
                                  "--controller", "abc", "--mode", "sampled", "--T", "1", "--out", str(out),
                                  "--quiet"])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader(out.open()))
    sc = h.examples.example1()
    for row, c in zip(rows, (5.0, 30.0), strict=True):
        direct = h.simulate(sc, sc.controller("abc").replace(c=c), mode="sampled", T=1.0).mse()
        assert np.isclose(float(row["mse"]), direct, rtol=1e-10)


def test_sweep_verb_draw_seed_seeds_the_draws(tmp_path):
    # --draw-seed is the seed of the random draws (the library's sweep(seed=...)); the old --seed is gone (#13)
    def cli(seed: str, name: str) -> list[float]:
        out = tmp_path / f"{name}.csv"
        r = CliRunner().invoke(main, ["sweep", "example1", "--param", "plant.a", "--range", "0.5", "1.5", "--runs",
                                      "2", "--random", "--draw-seed", seed, "--mode", "sampled", "--T", "0.05",
                                      "--out", str(out), "--quiet"])
        assert r.exit_code == 0, r.output
        return [float(x["plant.a"]) for x in csv.DictReader(out.open())]

    lib = h.sweep("example1", {"plant.a": h.sweeps.uniform(0.5, 1.5)}, runs=2, seed=3, mode="sampled", T=0.05,
                  progress=False)
    assert cli("3", "a") == lib.table["plant.a"].tolist()
    assert cli("4", "b") != cli("3", "c")
    r = CliRunner().invoke(main, ["sweep", "example1", "--param", "plant.a", "--range", "0.5", "1.5", "--random",
                                  "--seed", "3", "--out", str(tmp_path / "d.csv")])
    assert r.exit_code == 2 and "No such option '--seed'" in r.output
