"""The `hysfuzz sweep` verb: table, summary, plot, and the no-overwrite rule."""

from __future__ import annotations

import csv
import json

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


# -- round three (#23) ----------------------------------------------------------------------------------------
import dataclasses  # noqa: E402
import http.server  # noqa: E402
import inspect  # noqa: E402
import os  # noqa: E402
import socket  # noqa: E402
import threading  # noqa: E402
from pathlib import Path  # noqa: E402

import click  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from cli_helpers import assert_cli_error, invoke  # noqa: E402

import hysfuzz.sweeps.core as sweep_core  # noqa: E402
from hysfuzz.sweeps import params as SP  # noqa: E402

CUBIC = str(Path(__file__).parent / "data" / "cubic_plant.py")
FAST = ["--mode", "sampled", "--quiet"]


@pytest.fixture
def no_runs(monkeypatch):
    monkeypatch.setattr(sweep_core, "_run_chunk", lambda *a, **k: pytest.fail("ran before the check"))


def _value_names() -> set[str]:
    """The names a run's value can go by: every field of a Scenario (but the sensor and the observer, objects
    whose arguments are named below), every keyword of the examples' builders, the initial states, and the run's
    sample time dt (a builder of your own may take it)."""
    names = {f.name for f in dataclasses.fields(h.Scenario)} - {"sensor", "observer"} | set(SP.RUNTIME) | {"dt"}
    for fn in h.examples.EXAMPLES.values():
        names |= set(inspect.signature(fn).parameters)
    return names


#: the output-feedback options (their keyword of Scenario.output_feedback / run_example) -> the argument of the
#: sensor or observer they set, which a sweep names sensor.<arg> / observer.<arg>
_FEEDBACK_OPTIONS = {"noise": "sensor.noise_std", "quantum": "sensor.quantum", "delay": "sensor.delay",
                     "noise_seed": "sensor.seed", "observer_eps": "observer.eps", "levant_L": "observer.L"}


def _fixing_options() -> dict[str, str]:
    """Every option of the sweep verb named like a run's value: name -> the option."""
    cmd = main.commands["sweep"]
    opts = {p.name: max(p.opts, key=len) for p in cmd.params if isinstance(p, click.Option)}
    return {**{k: v for k, v in opts.items() if k in _value_names()},
            **{name: opts[k] for k, name in _FEEDBACK_OPTIONS.items() if k in opts}}


def test_the_output_feedback_options_set_what_their_sweep_names_set():
    """_FEEDBACK_OPTIONS is right: each option's value is the sensor's / observer's argument of that name."""
    import hysfuzz.reproduction.runs as R

    opts = R.feedback_options(measure="y", observer="high-gain", noise=1e-4, quantum=2e-4, delay=1,
                              observer_eps=0.004, levant_L=None, noise_seed=7)
    sc = h.examples.example1().output_feedback(opts.pop("measure"), **opts)
    got = {"noise": 1e-4, "quantum": 2e-4, "delay": 1, "noise_seed": 7, "observer_eps": 0.004}
    for k, v in got.items():
        head, arg = _FEEDBACK_OPTIONS[k].split(".")
        assert getattr(sc, head)._init_args[arg] == v, k
    lev = h.examples.example1().output_feedback(observer="levant", levant_L=3.0)
    assert lev.observer._init_args[_FEEDBACK_OPTIONS["levant_L"].split(".")[1]] == 3.0


def test_the_table_of_fixing_options_is_every_option_named_like_a_value():
    from hysfuzz.cli import sweep as sweep_cli

    assert _fixing_options() == sweep_cli.FIXED_BY_OPTION  # one table, derived here independently


@pytest.mark.parametrize("name,option,spelling", [
    (name, option, spelling) for name, option in sorted(_fixing_options().items())
    for spelling in ([""] if name.startswith(("sensor.", "observer.")) else ["", "plant."])])
def test_an_option_that_fixes_the_swept_parameter_is_refused(tmp_path, no_runs, name, option, spelling):
    # example 1 takes u_max; the cubic plant's build(gamma1, gamma2, T) takes T; dt is no builder keyword of
    # either (refused as such if the pair were not): the pair is refused first, naming both, before any run
    source = CUBIC if name == "T" else "example1"
    value = {"u_max": "5", "T": "0.5", "dt": "0.002", "sensor.delay": "1", "sensor.seed": "2"}.get(name, "0.004")
    feedback = ["--measure", "y", "--observer", "levant" if name == "observer.L" else "high-gain"] \
        if name.startswith(("sensor.", "observer.")) else []
    line = assert_cli_error(["sweep", f"{source}:build" if source == CUBIC else source, "--param",
                             f"{spelling}{name}", "--range", "0.5", "2", "--runs", "2", option, value, *FAST,
                             *feedback, "--out", str(tmp_path / "a.csv")], f"--param {spelling}{name}", option)
    assert "both set" in line
    assert sorted(os.listdir(tmp_path)) == []


def test_a_sweep_of_the_sensor_noise_runs_output_feedback(tmp_path):
    """--measure y --observer ... --param sensor.noise_std: each row is simulate() of example 1 measuring y with
    that noise (and the other options given: --delay 1 reaches every run)."""
    out = tmp_path / "a.csv"
    r = invoke(["sweep", "example1", "--param", "sensor.noise_std", "--range", "0", "2e-4", "--runs", "2",
                "--measure", "y", "--observer", "luenberger", "--delay", "1", "--T", "0.5", *FAST, "--out", str(out)])
    assert r.exit_code == 0, r.output
    tab = pd.read_csv(out)
    assert tab["sensor.noise_std"].tolist() == [0.0, 2e-4]
    for noise, mse in zip(tab["sensor.noise_std"], tab["mse"], strict=True):
        sc = h.examples.example1().output_feedback(noise=noise, delay=1, observer="luenberger")
        assert mse == pytest.approx(h.simulate(sc, mode="sampled", T=0.5).mse(), rel=1e-12)


def test_the_sensors_integer_arguments_are_integer_parameters(tmp_path):
    """sensor.seed and sensor.delay take integers (the sensor's own are ints): a grid of distinct integers, each
    run the scenario measuring y with that noise seed; a fractional range is refused."""
    out = tmp_path / "a.csv"
    r = invoke(["sweep", "example1", "--param", "sensor.seed", "--range", "0", "2", "--runs", "3", "--measure", "y",
                "--noise", "1e-4", "--observer", "high-gain", "--T", "0.3", *FAST, "--out", str(out)])
    assert r.exit_code == 0, r.output
    tab = pd.read_csv(out)
    assert tab["sensor.seed"].tolist() == [0, 1, 2]
    for seed, mse in zip(tab["sensor.seed"], tab["mse"], strict=True):
        sc = h.examples.example1().output_feedback(noise=1e-4, observer="high-gain", seed=int(seed))
        assert mse == pytest.approx(h.simulate(sc, mode="sampled", T=0.3).mse(), rel=1e-12)
    assert len(set(tab["mse"])) == 3  # each seed its own noise
    assert_cli_error(["sweep", "example1", "--param", "sensor.delay", "--range", "0", "1.5", "--runs", "2",
                      "--measure", "y", "--observer", "high-gain", *FAST, "--out", str(tmp_path / "b.csv")],
                     "--param sensor.delay takes integers")


def test_a_sweep_refuses_an_output_feedback_option_without_measure(tmp_path, no_runs):
    assert_cli_error(["sweep", "example1", "--param", "plant.a", "--range", "0.5", "1", "--runs", "2", "--noise",
                      "1e-4", *FAST, "--out", str(tmp_path / "a.csv")], "--noise", "--measure y")
    assert_cli_error(["sweep", "example1", "--param", "sensor.quantum", "--range", "0", "1e-4", "--runs", "2",
                      *FAST, "--out", str(tmp_path / "a.csv")], "sensor.quantum", "has no sensor")
    assert sorted(os.listdir(tmp_path)) == []


def test_the_swept_u_max_without_the_option_runs_every_value(tmp_path):
    out = tmp_path / "a.csv"
    r = invoke(["sweep", "example1", "--param", "u_max", "--range", "0.5", "2", "--runs", "2", "--T", "0.5", *FAST,
                "--out", str(out)])
    assert r.exit_code == 0, r.output
    tab = pd.read_csv(out)
    assert tab["u_max"].tolist() == [0.5, 2.0]
    for u, mse in zip(tab["u_max"], tab["mse"], strict=True):
        assert np.isclose(mse, h.simulate(h.examples.example1(u_max=u), mode="sampled", T=0.5).mse(), rtol=1e-10)


def _store(tmp: Path) -> None:
    """A real store of the sweep the test resumes."""
    h.sweep("example1", {"seed": [0, 1]}, store=tmp / "s.sqlite", mode="sampled", T=0.5, progress=False)


def _hard_link(tmp: Path) -> list[str]:
    _store(tmp)
    os.link(tmp / "s.sqlite", tmp / "h.csv")
    return ["--out", str(tmp / "h.csv"), "--store", str(tmp / "s.sqlite")]


def _symlink(tmp: Path) -> list[str]:
    _store(tmp)
    (tmp / "l.csv").symlink_to(tmp / "s.sqlite")
    return ["--out", str(tmp / "l.csv"), "--store", str(tmp / "s.sqlite")]


def _relative(tmp: Path) -> list[str]:
    os.chdir(tmp)
    return ["--out", "a.csv", "--store", str(tmp / "a.csv")]


def _dotted(tmp: Path) -> list[str]:
    (tmp / "d").mkdir()
    return ["--out", str(tmp / "d" / ".." / "a.csv"), "--store", str(tmp / "a.csv")]


SAME = {
    "same_name": (lambda t: ["--out", str(t / "a.csv"), "--store", str(t / "a.csv")], "are the same file"),
    "default_store_name": (lambda t: ["--out", str(t / "x.sweep.sqlite")], "named like a sweep store"),
    "sqlite_both": (lambda t: ["--out", str(t / "a.sqlite"), "--store", str(t / "a.sqlite")],
                    "named like a sweep store"),
    "relative_absolute": (_relative, "are the same file"),
    "dot_dot": (_dotted, "are the same file"),
    "symlink": (_symlink, "are the same file"),
    "hard_link": (_hard_link, "are the same file"),
    "wal_file": (lambda t: ["--out", str(t / "s.sqlite-wal"), "--store", str(t / "s.sqlite")],
                 "are the same file"),
}


@pytest.mark.parametrize("case", list(SAME))
def test_an_export_that_is_the_store_is_refused(tmp_path, monkeypatch, case):
    monkeypatch.chdir(tmp_path)
    make, frag = SAME[case]
    outs = make(tmp_path)
    monkeypatch.setattr(sweep_core, "_run_chunk", lambda *a, **k: pytest.fail("ran before the check"))
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert_cli_error(["sweep", "example1", "--param", "seed", "--range", "0", "1", "--runs", "2", "--T", "0.5",
                      *FAST, *outs], "--out", frag)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before
    with pytest.raises(h.errors.ParameterError, match=frag):  # the library: the same rule
        h.sweep("example1", {"seed": [0]}, out=outs[1], store=outs[3] if len(outs) > 2 else None, progress=False)


@pytest.mark.parametrize("target", ["--out", "--store"])
def test_a_plot_that_is_the_export_or_the_store_is_refused(tmp_path, no_runs, target):
    args = ["--out", str(tmp_path / "a.png"), "--store", str(tmp_path / "s.png")]
    same = args[args.index(target) + 1]
    assert_cli_error(["sweep", "example1", "--param", "seed", "--range", "0", "1", "--runs", "2", *FAST, *args,
                      "--plot", same], "--plot", target, "are the same file")
    assert os.listdir(tmp_path) == []


def test_an_integer_parameter_runs_exactly_what_was_asked_or_is_refused(tmp_path, no_runs):
    base = ["sweep", "example1", "--param", "seed", "--T", "0.5", *FAST, "--out", str(tmp_path / "s.csv")]
    assert_cli_error([*base, "--range", "0", "2", "--runs", "11"], "--runs 11", "3 integers", "--range 0 2",
                     "seed")
    assert_cli_error([*base, "--range", "0.5", "3.5", "--runs", "3"], "seed takes integers", "0.5", "3.5")
    assert_cli_error([*base, "--range", "0", "3.5", "--runs", "2", "--random"], "seed takes integers")
    # abc.n, the ABC's order, is an integer argument of the controller
    assert_cli_error(["sweep", "example1", "--param", "abc.n", "--controller", "abc", "--range", "1", "2",
                      "--runs", "3", *FAST, "--out", str(tmp_path / "n.csv")], "--runs 3", "2 integers", "abc.n")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("lo,hi,runs", [(0, 2, 3), (0, 10, 4), (3, 9, 7), (-2, 2, 1)])
def test_an_integer_grid_has_runs_distinct_integers_within_the_range(tmp_path, monkeypatch, lo, hi, runs):
    seen = {}

    def fake(source, spec, **kw):
        seen.update(spec)
        raise h.errors.ParameterError("stop")

    monkeypatch.setattr(h.sweeps, "sweep", fake)
    invoke(["sweep", "example1", "--param", "seed", "--range", str(lo), str(hi), "--runs", str(runs), *FAST,
            "--out", str(tmp_path / "s.csv")])
    vals = seen["seed"]
    assert len(vals) == len(set(vals)) == runs and all(isinstance(v, int) and lo <= v <= hi for v in vals)
    assert vals[0] == lo and (runs == 1 or vals[-1] == hi)
    # the grid is np.linspace's, rounded to the nearest integer
    assert vals == [int(np.floor(v + 0.5)) for v in np.linspace(lo, hi, runs)]


def test_random_integer_draws_give_exactly_runs_rows_within_the_range(tmp_path):
    out = tmp_path / "r.csv"
    r = invoke(["sweep", "example1", "--param", "seed", "--range", "0", "2", "--runs", "11", "--random", "--T",
                "0.05", *FAST, "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith("11 runs (11 ok, 0 failed)")
    seeds = pd.read_csv(out)["seed"].tolist()
    rng = np.random.default_rng(0)  # --draw-seed 0: numpy's integers in [0, 3)
    assert seeds == [int(rng.integers(0, 3)) for _ in range(11)] and set(seeds) <= {0, 1, 2}


def test_mse_after_plot_with_no_finite_value_is_refused_and_writes_no_png(tmp_path, no_runs):
    png = tmp_path / "p.png"
    assert_cli_error(["sweep", "example1", "--param", "plant.a", "--range", "0.5", "1", "--runs", "2", "--T", "0.5",
                      *FAST, "--metric", "mse_after", "--plot", str(png), "--out", str(tmp_path / "a.csv")],
                     "mse_after", "--T 0.5", "nothing to plot")
    assert os.listdir(tmp_path) == []


def test_mse_after_plot_of_runs_shorter_than_1_s_from_the_scenario_is_refused(tmp_path):
    # the cubic plant's own T keyword (not --T): every run is shorter than 1 s, found after the runs
    png, out = tmp_path / "p.png", tmp_path / "b.csv"
    r = invoke(["sweep", f"{CUBIC}:build", "--param", "T", "--range", "0.5", "0.8", "--runs", "2", *FAST,
                "--metric", "mse_after", "--plot", str(png), "--out", str(out)])
    assert r.exit_code == 2 and "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no run has a finite mse_after" in lines[0] and "no plot written" in lines[0]
    assert "2 runs (2 ok, 0 failed)" in r.stdout and "mse_after: no run has a finite value" in r.stdout
    assert sorted(os.listdir(tmp_path)) == ["b.csv", "b.sweep.sqlite"]  # no png, no temp file
    assert pd.read_csv(out)["mse_after"].isna().all()


def test_the_summary_of_a_metric_no_run_has_a_finite_value_of(tmp_path):
    # the text path's own case of the class of #23's run crash: idxmin of an all-NaN column was a traceback
    out = tmp_path / "a.csv"
    r = invoke(["sweep", "example1", "--param", "plant.a", "--range", "0.5", "1", "--runs", "2", "--T", "0.5",
                *FAST, "--metric", "mse_after", "--out", str(out)])
    assert r.exit_code == 0, (r.stdout, r.stderr, r.exception)
    assert r.stdout.strip().splitlines()[1] == ("mse_after: no run has a finite value (the MSE over t >= 1 s of "
                                                "runs shorter than that)")
    assert pd.read_csv(out)["mse_after"].isna().all()


KINDS = {
    "bounded": ("example1", ["--param", "plant.a", "--range", "0.5", "1.5", "--runs", "2"]),
    "unbounded": ("example1", ["--param", "plant.a", "--range", "0.5", "1.5", "--runs", "2", "--u-max", "inf"]),
    "swept_unbounded": ("example1", ["--param", "u_max", "--range", "5", "10", "--runs", "2"]),
    "own_file": (f"{CUBIC}:build", ["--param", "gamma1", "--range", "10", "20", "--runs", "2"]),
    "module_function": ("hysfuzz.examples:example1", ["--param", "seed", "--range", "0", "1", "--runs", "2",
                                                      "--u-max", "inf"]),
}


@pytest.mark.parametrize("kind", list(KINDS))
def test_the_text_output_of_every_kind_of_scenario(tmp_path, kind):
    source, args = KINDS[kind]
    out = tmp_path / "a.csv"
    r = invoke(["sweep", source, *args, "--T", "0.5", *FAST, "--out", str(out)])
    assert r.exit_code == 0, (r.stdout, r.stderr, r.exception)
    tab = pd.read_csv(out)
    param = args[1]
    lines = r.stdout.strip().splitlines()
    assert lines[0].startswith("2 runs (2 ok, 0 failed) in ") and lines[0].endswith(f"-> {out}")
    best = tab.loc[tab["mse"].idxmin()]
    assert lines[1] == (f"mse: min {tab['mse'].min():.6g} at {param} = {float(best[param]):g}, "
                        f"max {tab['mse'].max():.6g}, median {tab['mse'].median():.6g}")
    if "--u-max" in args:
        assert all(json.loads(x)["build"]["u_max"] == float("inf") for x in tab["resolved"])


def test_a_failed_run_line_of_an_unbounded_sweep(tmp_path, monkeypatch):
    from hysfuzz.sweeps import runner

    real = runner._one

    def one(spec, i, p):
        row, res = real(spec, i, p)
        if i == 1:
            row.update(status="failed", error="SimulationError: made to fail")
        return row, res

    monkeypatch.setattr(runner, "_one", one)
    r = invoke(["sweep", "example1", "--param", "u_max", "--range", "5", "10", "--runs", "2", "--T", "0.5", *FAST,
                "--out", str(tmp_path / "a.csv")])
    assert r.exit_code == 0, r.output
    assert "run 1 (u_max = 10) failed: SimulationError: made to fail" in r.stdout


class _Http(http.server.BaseHTTPRequestHandler):
    def do_HEAD(self):  # noqa: N802
        self.send_response(200)
        self.end_headers()

    def do_GET(self):  # noqa: N802
        self.do_HEAD()

    def log_message(self, *a):
        pass


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # closed when the block ends: nothing listens there


def test_a_scheduler_address_that_is_an_http_server_is_one_line(tmp_path, no_runs):
    server = http.server.HTTPServer(("127.0.0.1", 0), _Http)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        port = server.server_address[1]
        assert_cli_error(["sweep", "example1", "--param", "seed", "--range", "0", "1", "--runs", "2", *FAST,
                          "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path / "a.csv")],
                         "--scheduler", "an HTTP server answered", "HTTP/1.0 200 OK", f"127.0.0.1:{port}",
                         "not a Dask scheduler")
    finally:
        server.shutdown()
        server.server_close()
    assert os.listdir(tmp_path) == []


def test_a_scheduler_address_where_nothing_listens_is_one_line(tmp_path, no_runs):
    pytest.importorskip("distributed")
    port = _closed_port()
    assert_cli_error(["sweep", "example1", "--param", "seed", "--range", "0", "1", "--runs", "2", *FAST,
                      "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path / "a.csv")],
                     "--scheduler", f"nothing listens at 127.0.0.1:{port}", "Connection refused")


def test_a_scheduler_that_speaks_something_else_is_one_line(no_runs):
    from hysfuzz.errors import ParameterError
    from hysfuzz.sweeps.workers import probe_scheduler

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def greet():
        c, _ = srv.accept()
        c.sendall(b"SSH-2.0-OpenSSH_9.6\r\n")
        c.close()

    threading.Thread(target=greet, daemon=True).start()
    try:
        with pytest.raises(ParameterError, match=r"answered b'SSH-2.0.*not a Dask scheduler"):
            probe_scheduler(f"tcp://127.0.0.1:{srv.getsockname()[1]}", 5.0)
    finally:
        srv.close()
    with pytest.raises(ParameterError, match="not a scheduler address"):
        probe_scheduler("tcp://127.0.0.1", 1.0)
