"""The Prandtl-Ishlinskii inverse inside a controller goes through the C code generator (#9 item 2, #5)."""

import pytest

import hysfuzz as h
from hysfuzz.study import study_models


@pytest.fixture(scope="module")
def compensated():
    pi = study_models()["prandtl_ishlinskii"]
    sc = h.examples.example1()
    sc = sc.replace(plant=sc.plant.with_hysteresis(pi))
    ff = h.FeedForwardCompensated(sc.controller("iafc").replace(c=1.0, d=0.0), pi.inverse())
    return sc, ff


def test_pi_inverse_compensated_controller_exports_and_matches(compensated, tmp_path):
    if h.codegen.find_compiler() is None:
        pytest.skip("no C compiler on this machine")
    sc, ff = compensated
    ex = h.codegen.export(ff, tmp_path / "gen", sample_time=1e-3, scenario=sc)
    rep = h.codegen.verify(ff, ex, scenario=sc, T=1.0, n_points=200)
    assert rep.ok, "\n".join(rep.lines())
    assert rep.closed_loop_max_rel <= 1e-9
    # the compensator's state is part of the exported controller state
    assert {"ff_h", "ff_v"} <= set(ff.blocks) and ex.manifest["n_states"] == ff.n_states
