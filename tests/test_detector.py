"""The direction detector (#16): its law against an independent transcription, its defaults and their checks,
the chattering it removes (sampled reversals against the continuous loop), and the page that reports it."""

from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import hysfuzz as h
from hysfuzz._frozen import Frozen
from hysfuzz.errors import ParameterError
from hysfuzz.reproduction.detector import DetectorRow, detector_markdown, meets_target
from hysfuzz.reproduction.metrics import reversals

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ("example1", "example2", "example3")


def _numpy_detector(v: np.ndarray, band: float, width: float, p0: float = 0.0) -> np.ndarray:
    """The sampled detector of docs/direction.md, written out in numpy: s_k = sat((v_k - p_{k-1}) / width),
    then p_k = clip(p_{k-1}, v_k - band, v_k + band); width 0: the sign, kept when v_k = p_{k-1}."""
    p, s_prev, out = p0, 0.0, []
    for vk in v:
        gap = vk - p
        if width > 0:
            s = min(max(gap / width, -1.0), 1.0)
        else:
            s = 1.0 if gap > 0 else (-1.0 if gap < 0 else s_prev)
        p = min(max(p, vk - band), vk + band)
        out.append(s)
        s_prev = s
    return np.array(out)


def _casadi_detector(ctrl, v: np.ndarray, p0: float = 0.0) -> np.ndarray:
    vs, ms = ca.SX.sym("v"), ca.SX.sym("m", 2)
    s, m_next = ctrl.direction(vs, ms)
    f = ca.Function("direction", [vs, ms], [s, m_next])
    m, out = np.array([p0, 0.0]), []
    for vk in v:
        s_k, m = f(vk, m)
        m = np.asarray(m).ravel()
        out.append(float(s_k))
    return np.array(out)


@pytest.fixture(scope="module")
def iafc():
    return h.examples.example1().controller("iafc")


@pytest.mark.parametrize(("band", "width"), [(0.1, 0.1), (0.1, 0.05), (0.1, 0.0), (0.0, 0.0), (0.3, 0.2)])
def test_sampled_detector_equals_its_transcription(iafc, band, width):
    rng = np.random.default_rng(7)
    # a command with slow motion, reversals and wiggles of the size of the band
    t = np.arange(3000) * 1e-3
    v = np.sin(2.3 * t) + 0.08 * np.sin(170 * t) + 0.01 * rng.standard_normal(t.size)
    ctrl = iafc.replace(direction_band=band, direction_width=width)
    np.testing.assert_array_equal(_casadi_detector(ctrl, v), _numpy_detector(v, band, width))


def test_zero_band_and_width_is_the_sign_of_the_increment(iafc):
    v = np.array([0.0, 0.5, 0.7, 0.7, 0.2, -0.1, 0.3])
    s = _casadi_detector(iafc.replace(direction_band=0.0, direction_width=0.0), v)
    np.testing.assert_array_equal(s, [0.0, 1.0, 1.0, 1.0, -1.0, -1.0, 1.0])  # kept at the repeat, 0 at the start


def test_steady_motion_gives_the_exact_sign_and_a_reversal_passes_the_layer(iafc):
    v = np.r_[np.linspace(0, 1, 101), np.linspace(1, 0, 101)[1:]]  # up by 0.01 a sample, then down
    s = _casadi_detector(iafc, v)  # band = width = 0.1
    assert np.all(s[11:101] == 1.0)  # moving up, past the first band: the paper's sgn, exactly
    back = s[101:]
    assert np.all(np.diff(back) <= 0) and back[-1] == -1.0
    # linear through the layer: s = sat((v - p) / w) with p = 0.9 held while v retreats over [0.8, 1.0]
    k = np.arange(1, 21)
    np.testing.assert_allclose(back[:20], np.clip((1 - 0.01 * k - 0.9) / 0.1, -1, 1), atol=1e-12)


def test_symbolic_width_selects_the_exact_sign_at_zero(iafc):
    """The exported C's runtime width: the template with symbols equals the numeric controllers at 0 and > 0."""
    b, w = ca.SX.sym("b"), ca.SX.sym("w")
    tpl = iafc.parametric({"direction_band": b, "direction_width": w})
    vs, ms = ca.SX.sym("v"), ca.SX.sym("m", 2)
    f = ca.Function("d", [vs, ms, b, w], list(tpl.direction(vs, ms)))
    rng = np.random.default_rng(2)
    for band, width in ((0.1, 0.0), (0.1, 0.04), (0.2, 0.2)):
        num = iafc.replace(direction_band=band, direction_width=width)
        g = ca.Function("n", [vs, ms], list(num.direction(vs, ms)))
        for _ in range(50):
            v, m = rng.uniform(-0.5, 0.5), np.array([rng.uniform(-0.5, 0.5), rng.choice([-1.0, 0.0, 1.0])])
            a, c = f(v, m, band, width), g(v, m)
            assert float(a[0]) == float(c[0]) and np.array_equal(np.asarray(a[1]), np.asarray(c[1]))


def test_default_width_follows_the_band_also_in_a_template(iafc):
    assert iafc.direction_width == iafc.direction_band == 0.1
    assert iafc.replace(direction_band=0.3).direction_width == 0.3
    assert iafc.replace(direction_width=0.05).replace(direction_band=0.3).direction_width == 0.05
    b = ca.SX.sym("b")
    tpl = iafc.parametric({"direction_band": b})  # a sweep of iafc.direction_band: the width is the band's symbol
    assert ca.is_equal(ca.SX(tpl.direction_width), b)


@pytest.mark.parametrize(("kw", "words"), [
    ({"direction_width": 0.2}, ["direction_width must not exceed direction_band", "0.2"]),
    ({"direction_width": -0.01}, ["direction_width must be non-negative"]),
    ({"direction_width": float("nan")}, ["direction_width"]),
    ({"direction_band": 0.0}, None),  # the width follows the band to 0: accepted
    ({"direction_band": 0.0, "direction_width": 0.1}, ["direction_width must not exceed direction_band"]),
])
def test_width_checked_before_any_work(iafc, kw, words):
    if words is None:
        assert iafc.replace(**kw).direction_width == 0.0
        return
    with pytest.raises(ParameterError) as ei:
        iafc.replace(**kw)
    for w in words:
        assert w in str(ei.value)


def test_the_controller_key_covers_every_constructor_argument():
    """A changed argument must give another key: the simulator caches its runners by key (a missing
    direction_source once let a second run reuse the first one's loop and print its MSE)."""
    seen: dict[type, Frozen] = {}

    def walk(o):
        if isinstance(o, Frozen) and type(o) not in seen:
            seen[type(o)] = o
            for v in o._init_args.values():
                walk(v)
        elif isinstance(o, dict):
            for v in o.values():
                walk(v)
        elif isinstance(o, (list, tuple)):
            for v in o:
                walk(v)

    for build in h.examples.EXAMPLES.values():
        # with output feedback, so that the sensor and the observer (left out of the key when None) are walked too
        sc = build().output_feedback(noise=1e-4)
        walk(sc)
    assert {"Sensor", "HighGainObserver"} <= {cls.__name__ for cls in seen}
    expected = {"Reference": {"fn", "derivatives"}}  # keyed by the expressions of whichever of the two is given
    for cls, obj in seen.items():
        missing = set(obj._init_args) - set(obj._key_fields()) - expected.get(cls.__name__, set())
        assert not missing, f"{cls.__name__}: {missing} not in the value key"
    c = h.examples.example2().controller("iafc")
    for change in ({"direction_source": "reference"}, {"direction_width": 0.05}, {"direction_band": 0.2}):
        assert c.replace(**change).key != c.key, change


def test_a_changed_direction_source_reaches_the_run():
    sc = h.examples.example2()
    c = sc.controller("iafc")
    first = h.simulate(sc, c, mode="sampled").mse()
    other = h.simulate(sc, c.replace(direction_source="reference"), mode="sampled").mse()
    h.simulation.clear_cache()
    fresh = h.simulate(sc, c.replace(direction_source="reference"), mode="sampled").mse()
    assert other == fresh and abs(other - first) > 1e-3 * first


@pytest.fixture(scope="module")
def default_rows():
    """The IAFC of examples 1-3 at the default width, both modes, with and without the bound (the page's rows)."""
    rows, exact = [], {}
    for u_max in (10.0, float("inf")):
        for name in EXAMPLES:
            sc = h.examples.EXAMPLES[name](u_max=u_max)
            c = sc.controller("iafc")
            rc = h.simulate(sc, c, mode="continuous")
            rs = h.simulate(sc, c, mode="sampled")
            rows.append(DetectorRow(name, u_max, 1.0, c.direction_width, reversals(rc.u), reversals(rs.u),
                                    rc.mse(), rs.mse()))
            e = h.simulate(sc, c.replace(direction_width=0.0), mode="sampled")
            exact[(name, u_max)] = DetectorRow(name, u_max, 0.0, 0.0, None, reversals(e.u), None, e.mse())
    return rows, exact


def test_sampled_loop_does_not_chatter_at_the_default(default_rows):
    """Sampled reversals within 2x of the continuous loop's, the MSE within 5 % of the exact sign's (#16)."""
    rows, exact = default_rows
    for r in rows:
        ok, why = meets_target(r, exact[(r.example, r.u_max)], r.reversals_continuous)
        assert ok, (r, why)
        assert r.reversals_sampled <= 2 * r.reversals_continuous


def test_the_rule_fails_the_exact_sign_and_a_costly_width(default_rows):
    rows, exact = default_rows
    for r in rows:
        ex = exact[(r.example, r.u_max)]
        chatter = DetectorRow(r.example, r.u_max, 0.0, 0.0, r.reversals_continuous, ex.reversals_sampled,
                              r.mse_continuous, ex.mse_sampled)
        ok, why = meets_target(chatter, ex, r.reversals_continuous)  # the exact sign chatters: thousands
        assert not ok and "reversals" in why, (r.example, r.u_max, why)
        costly = DetectorRow(r.example, r.u_max, 1.0, 0.1, r.reversals_continuous, r.reversals_sampled,
                             r.mse_continuous, 1.06 * ex.mse_sampled)
        ok, why = meets_target(costly, ex, r.reversals_continuous)
        assert not ok and "MSE" in why
    assert not meets_target(DetectorRow("e", 1.0, 1.0, 0.1, None, 3, None, 1.0), None, 5)[0]  # a failed run


def test_limits_page_reports_the_default_rows(default_rows):
    """docs/limits.md's generated table holds the numbers these runs give (python scripts/detector.py --write)."""
    rows, _ = default_rows
    text = (ROOT / "docs" / "limits.md").read_text()
    block = re.search(r"<!-- detector table: generated by scripts/detector.py -->(.*?)<!-- end detector table -->",
                      text, re.S)
    assert block, "docs/limits.md has no generated detector table"
    for u_max in (10.0, float("inf")):
        line = next((ln for ln in block.group(1).splitlines() if ln.startswith(f"| {u_max:g} | 1 (0.1) |")), None)
        assert line is not None, f"no default row for u_max = {u_max:g}"
        mine = detector_markdown([r for r in rows if r.u_max == u_max]).splitlines()[2]
        cells = [c.strip() for c in mine.split("|")[3:-2]]
        page = [c.strip() for c in line.split("|")[3:-2]]
        assert cells == page, (u_max, cells, page)
        assert line.rstrip().endswith("| met |")


def test_jit_cache_leaves_no_temporaries_and_no_casadi_warnings(tmp_path):
    """A continuous run that compiles, then one that loads the compiled Functions, each in a fresh process:
    CasADi's jit temporaries are its own to remove (hysfuzz removing them made CasADi warn "Failed to remove"
    at exit), and the binary copies a load writes are removed (they used to pile up in the cache)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, HYSFUZZ_CACHE_DIR=str(tmp_path), PYTHONPATH=str(ROOT))
    code = ("import hysfuzz as h, hysfuzz.simulation as s; s.use_compiled_loop(True); "
            "print(h.simulate(h.examples.example1(), T=1.0, mode='continuous').mse())")
    outs = []
    for _ in range(2):  # build, then load
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=tmp_path,
                           timeout=300)
        assert p.returncode == 0, p.stderr
        assert "Failed to remove" not in p.stderr and "WARNING" not in p.stderr, p.stderr
        outs.append(float(p.stdout.strip().splitlines()[-1]))
    assert outs[0] == outs[1]
    assert sorted(os.listdir(tmp_path / "jit")) == [".lock"]
    assert list(tmp_path.glob("cvodes_*.casadi")), "the compiled integrator was not cached"
    assert not [n for n in os.listdir(tmp_path) if n.startswith(("hysfuzz_jit", "tmp_casadi"))]  # the cwd too
