"""Measure a minimum-dwell direction detector on examples 1-3 (the dwell rows of docs/limits.md).

Run: python scripts/detector_dwell.py N BAND [reference]   (N: dwell in samples of 1 ms; about a minute)

The variant is not an option of hysfuzz (it does not meet the target, see docs/limits.md): it replaces
Controller.direction for this process only. After a flip, s is held for N samples while the extreme v_ext
follows v; the play operator of the default detector takes over afterwards. The memory keeps two entries,
m = [v_ext, q] with q = s (1 + age).
"""

from __future__ import annotations

import sys

import casadi as ca

import hysfuzz as h
from hysfuzz.controllers import base
from hysfuzz.reproduction.metrics import reversals

N, BAND = int(sys.argv[1]), float(sys.argv[2])
SOURCE = sys.argv[3] if len(sys.argv) > 3 else "command"
_play = base.Controller.direction


def direction(self, v, m):
    s_play, m_play = _play(self, v, ca.vertcat(m[0], ca.sign(m[1])))
    if N == 0:
        return s_play, m_play
    s_prev, age = ca.sign(m[1]), ca.fabs(m[1]) - 1
    held = ca.logic_and(s_prev != 0, age < N)
    s = ca.if_else(held, s_prev, s_play)
    e = ca.if_else(held, v, m_play[0])
    new_age = ca.if_else(held, age + 1, ca.if_else(s != s_prev, 0, ca.fmin(age + 1, N)))
    return s, ca.vertcat(e, s * (1 + new_age))


def main() -> None:
    base.Controller.direction = direction
    for ex in ("example1", "example2", "example3"):
        sc = h.examples.EXAMPLES[ex]()
        c = sc.controller("iafc").replace(direction_band=BAND, direction_source=SOURCE)
        r = h.simulate(sc, c, mode="sampled", raise_on_failure=False)
        if r.status != "ok":
            print(f"| {ex} | dwell {N} ms, band {BAND:g}, {SOURCE} | failed: {r.message[:90]} |")
        else:
            print(f"| {ex} | dwell {N} ms, band {BAND:g}, {SOURCE} | {reversals(r.u)} | {r.mse():.4e} |")


if __name__ == "__main__":
    main()
