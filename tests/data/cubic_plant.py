"""A plant that is not one of the paper's (issue #15): a user's scenario file for ``hysfuzz <verb> FILE.py:build``.

x1' = x2,  x2' = -0.5 x2 - x1^3 + (1 + 0.2 sin x1) w,  y = x1,
w the backlash-like hysteresis (2) with alpha = 1, B = 0.345, c = 3.1635; reference 0.5 sin t + 0.3 sin 2t.
"""

import casadi as ca
import numpy as np

import hysfuzz as hf


def build(gamma1: float = 20.0, gamma2: float = 0.5, T: float = 10.0) -> hf.Scenario:
    """The cubic plant with an IAFC and an ABC; ``gamma1``, ``gamma2`` are the IAFC's rates (26)-(27)."""
    hyst = hf.BacklashLike(alpha=1.0, B=0.345, c=3.1635)
    plant = hf.Plant(
        2,
        F=lambda x, t: -0.5 * x[1] - x[0] ** 3,
        g=lambda x, t: 1 + 0.2 * ca.sin(x[0]),
        hysteresis=hyst,
        name="cubic",
    )
    ref = hf.Reference(lambda t: 0.5 * ca.sin(t) + 0.3 * ca.sin(2 * t), name="0.5 sin t + 0.3 sin 2t")
    # the reference stays within |y_m| <= 0.8, |y_m'| <= 1.1: sets over [-1, 1] x [-2, 2]
    basis_f = hf.FuzzyBasis.uniform([-1.0, -2.0], [1.0, 2.0], 5)
    basis_g = hf.FuzzyBasis.uniform([-1.0, -2.0], [1.0, 2.0], 3, name="eta")
    iafc = hf.IAFC.for_plant(
        plant, basis_f, basis_g, (10.0, 1.0), gamma1=gamma1, gamma2=gamma2, Q=50.0,
        theta_f0=np.zeros(basis_f.size), theta_g0=np.ones(basis_g.size),
        projection=hf.Projection(eps=0.2),
    )
    abc = hf.AdaptiveBackstepping.for_plant(
        plant, lambda x: ca.vertcat(x[1], x[0] ** 3), 15.0, gamma=0.5, Gamma=0.5, eta=0.5,
    )
    return hf.Scenario(
        name="cubic", plant=plant, reference=ref, x0=[0.2, 0.0], controllers={"iafc": iafc, "abc": abc}, T=T,
        description="Issue #15's plant: x2' = -0.5 x2 - x1^3 + (1 + 0.2 sin x1) w, y_m = 0.5 sin t + 0.3 sin 2t.",
    )
