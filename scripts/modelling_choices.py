"""Measure the effect of each modelling choice on the IAFC's MSE (numbers for docs/modelling-choices.md).

Run: python scripts/modelling_choices.py [--write docs/modelling-choices.md]  (about two minutes on two cores)

``--write`` replaces the page's measured tables (from its first "## Measured:" heading to "## Reading the tables")
with the ones printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import hysfuzz as h


def row(label: str, r) -> str:
    return f"| {label} | {r.mse():.4e} | {r.mse(after=1.0):.4e} | {np.max(np.abs(np.diff(r.u))):.3g} |"


def tables() -> None:
    ex1 = h.examples.example1()
    print("## Measured: example 1: actuator time constant tau (continuous mode)\n")
    print("| tau (s) | MSE 0-20 s | MSE after 1 s | max |du| per ms |\n|---|---|---|---|")
    for tau in (1e-2, 3e-3, 1e-3, 3e-4):
        print(row(f"{tau:g}", h.simulate(ex1, "iafc", tau=tau)))
    print("\n## Measured: example 1: direction band of the sgn(du/dt) detector\n")
    print("| mode, band | MSE 0-20 s | MSE after 1 s | max |du| per ms |\n|---|---|---|---|")
    for mode in ("sampled", "continuous"):
        for band in (0.0, 0.03, 0.1, 0.3):
            c = ex1.controller("iafc").replace(direction_band=band)
            if mode == "continuous" and band == 0.0:
                continue  # band 0 makes the width 0: the exact sign, a discontinuous right-hand side for CVODES
            print(row(f"{mode}, {band:g}", h.simulate(ex1, c, mode=mode)))
    print("\n## Measured: example 1: seed of theta_f(0), theta_g(0) (sampled mode)\n")
    print("| seed | MSE 0-20 s | MSE after 1 s | max |du| per ms |\n|---|---|---|---|")
    for seed in range(5):
        print(row(str(seed), h.simulate(h.examples.example1(seed=seed), "iafc", mode="sampled")))
    print("\n## Measured: example 1: d of Assumption 2 and the feed-forward gain beta (sampled mode)\n")
    print("| choice | MSE 0-20 s | MSE after 1 s | max |du| per ms |\n|---|---|---|---|")
    base = ex1.controller("iafc")
    for label, c in (("d = (c - B)/alpha = 2.8185 (default)", base), ("d = 0 (no compensation)", base.replace(d=0.0)),
                     ("beta = 0 (no feed-forward)", base.replace(beta=0.0))):
        print(row(label, h.simulate(ex1, c, mode="sampled")))
    print("\n## Measured: example 2: theta_f(0), the missing Table 2 (sampled mode)\n")
    print("| theta_f(0) | MSE 0-20 s | MSE after 1 s | max |du| per ms |\n|---|---|---|---|")
    for choice in ("zeros", "uniform"):
        print(row(choice, h.simulate(h.examples.example2(theta_f0=choice), "iafc", mode="sampled")))
    print("\n## Measured: example 3: projection floor eps and friction smoothing (continuous mode)\n")
    print("| choice | MSE 0-20 s | MSE after 1 s | max |du| per ms |\n|---|---|---|---|")
    for eps in (0.05, 0.1, 0.2, 0.5):
        print(row(f"projection eps = {eps:g}", h.simulate(h.examples.example3(projection_eps=eps), "iafc")))
    for feps in (1e-2, 1e-3, 1e-4):
        print(row(f"friction tanh(x2/{feps:g})", h.simulate(h.examples.example3(friction_eps=feps), "iafc")))
    print(row("friction exact sgn (sampled mode)", h.simulate(h.examples.example3(friction_eps=0.0), "iafc",
                                                                mode="sampled")))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", type=Path, default=None, help="docs/modelling-choices.md to update")
    ns = ap.parse_args()
    if ns.write is None:
        tables()
        return
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        tables()
    text = ns.write.read_text()
    a, b = text.find("## Measured:"), text.find("## Reading the tables")
    if a < 0 or b < a:
        sys.exit(f"{ns.write}: no '## Measured:' ... '## Reading the tables' region")
    ns.write.write_text(text[:a] + buf.getvalue().strip() + "\n\n" + text[b:])
    print(buf.getvalue())
    print(f"wrote {ns.write}")


if __name__ == "__main__":
    main()
