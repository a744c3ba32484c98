"""Files (#8): results are written atomically, never overwritten without force, and load back bit-identical."""

from __future__ import annotations

import os
from dataclasses import fields

import numpy as np
import pytest

import hysfuzz as h
from hysfuzz.errors import OutputExistsError, SimulationError


@pytest.fixture(scope="module")
def result():
    return h.simulate(h.examples.example1(), mode="sampled", T=0.5)


@pytest.fixture(scope="module")
def failed():
    ctrl = h.examples.example1().controller("iafc").replace(modification=h.Modification(e_mod=1.0))
    return h.simulate(h.examples.example1(), ctrl, mode="sampled", T=1.0, raise_on_failure=False)


def _assert_identical(a: h.SimulationResult, b: h.SimulationResult):
    for f in fields(h.SimulationResult):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype and va.shape == vb.shape, f.name
            assert va.tobytes() == vb.tobytes(), f.name  # bit-identical (NaNs included)
        elif f.name == "diagnostics":
            assert list(va) == list(vb)
            for k in va:
                assert va[k].dtype == vb[k].dtype and va[k].tobytes() == vb[k].tobytes(), k
        elif isinstance(va, float) and np.isnan(va):
            assert np.isnan(vb)
        else:
            assert va == vb, f.name


@pytest.mark.parametrize("which", ["result", "failed"])
def test_save_load_bit_identical(which, request, tmp_path):
    res = request.getfixturevalue(which)
    p = res.save(tmp_path / "run.npz")
    back = h.SimulationResult.load(p)
    _assert_identical(res, back)
    assert back.summary() == res.summary() or np.isnan(res.wall_s)
    np.testing.assert_array_equal(back.theta_g, res.theta_g)
    if which == "failed":
        assert back.status == "failed" and back.message.startswith("sampled simulation of example1")


def test_save_adds_suffix_and_refuses_to_overwrite(result, tmp_path):
    p = result.save(tmp_path / "run")
    assert p.name == "run.npz" and p.exists()
    before = p.read_bytes()
    with pytest.raises(OutputExistsError, match=r"run\.npz exists; pass force=True"):
        result.save(tmp_path / "run.npz")
    assert p.read_bytes() == before
    short = h.simulate(h.examples.example1(), mode="sampled", T=0.1)
    short.save(p, force=True)
    assert h.SimulationResult.load(p).t.size == short.t.size


def test_csv_round_trip_and_no_overwrite(result, tmp_path):
    p = result.to_csv(tmp_path / "run.csv")
    with pytest.raises(OutputExistsError):
        result.to_csv(p)
    data = np.loadtxt(p, delimiter=",", skiprows=1)
    header = p.read_text().splitlines()[0].split(",")
    cols = dict(zip(header, data.T, strict=True))
    # %.17g round-trips doubles exactly
    for name, want in (("t", result.t), ("y", result.y), ("u", result.u), ("g_hat", result.diagnostics["g_hat"]),
                       ("theta_g_8", result.theta_g[:, 8])):
        assert cols[name].tobytes() == np.ascontiguousarray(want).tobytes(), name
    result.to_csv(p, force=True)


class _Boom(RuntimeError):
    pass


@pytest.mark.parametrize("writer", ["save", "to_csv"])
def test_interrupted_write_leaves_old_file_and_no_temporary(result, tmp_path, monkeypatch, writer):
    target = tmp_path / ("run.npz" if writer == "save" else "run.csv")
    target.write_bytes(b"old contents")
    real = np.savez if writer == "save" else np.savetxt

    def half_then_fail(fh, *args, **kwargs):
        real(fh, *args, **kwargs) if writer == "save" else fh.write("t,y\n1,")
        raise _Boom("disk full")

    monkeypatch.setattr(np, "savez" if writer == "save" else "savetxt", half_then_fail)
    with pytest.raises(_Boom):
        getattr(result, writer)(target, force=True)
    assert target.read_bytes() == b"old contents"
    assert sorted(os.listdir(tmp_path)) == [target.name]  # the temporary file was removed


def test_partial_result_of_an_error_can_be_saved(tmp_path):
    ctrl = h.examples.example1().controller("iafc").replace(modification=h.Modification(e_mod=1.0))
    with pytest.raises(SimulationError) as info:
        h.simulate(h.examples.example1(), ctrl, mode="sampled", T=1.0)
    p = info.value.partial.save(tmp_path / "partial.npz")
    back = h.SimulationResult.load(p)
    _assert_identical(info.value.partial, back)
    assert back.t[-1] < info.value.time


def test_replace_block_rewrites_only_between_its_markers_and_refuses_a_page_without_them():
    import pytest

    from hysfuzz.reproduction._files import replace_block

    page = "intro\n<!-- B -->\nold table\n<!-- E -->\nrest\n<!-- B2 -->\nother\n<!-- E2 -->\n"
    out = replace_block(page, "new table", "<!-- B -->", "<!-- E -->")
    assert out == "intro\n<!-- B -->\n\nnew table\n<!-- E -->\nrest\n<!-- B2 -->\nother\n<!-- E2 -->\n"
    assert replace_block(out, "new table", "<!-- B -->", "<!-- E -->") == out  # idempotent
    with pytest.raises(ValueError, match="no <!-- X --> ... <!-- E --> block"):
        replace_block(page, "t", "<!-- X -->", "<!-- E -->")
