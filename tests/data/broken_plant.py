"""A user's scenario file with a mistake in it (tests of the one-line error naming the line)."""

import hysfuzz as hf


def helper(n):
    return hf.Plant(n, F=lambda x, t: x[0], g=lambda x, t: 1.0, hysteresis=hf.BacklashLike(1.0, 0.345, 3.1635))


def build():
    plant = helper(0)  # n = 0 is not a plant order: the error arises in helper, line 7
    return plant


def typo():
    return undefined_name  # noqa: F821  (line 16)


def not_a_scenario():
    return 42
