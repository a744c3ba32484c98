"""Random draws of sweep parameters (:class:`Distribution` and its constructors) and the plan of runs."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .._preflight import check_runs
from ..errors import ParameterError

__all__ = ["Distribution", "uniform", "loguniform", "normal", "integers", "choice"]


@dataclasses.dataclass(frozen=True)
class Distribution:
    """A random draw for a parameter: ``kind`` one of uniform, loguniform, normal, integers, choice."""

    kind: str
    args: tuple

    def draw(self, rng: np.random.Generator) -> Any:
        """One value from ``rng``."""
        if self.kind == "uniform":
            return float(rng.uniform(*self.args))
        if self.kind == "loguniform":
            lo, hi = self.args
            return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
        if self.kind == "normal":
            return float(rng.normal(*self.args))
        if self.kind == "integers":
            return int(rng.integers(*self.args))
        if self.kind == "choice":
            vals = self.args[0]
            return vals[int(rng.integers(len(vals)))]
        raise ParameterError(f"unknown distribution {self.kind!r}")


def uniform(low: float, high: float) -> Distribution:
    """Uniform in [low, high)."""
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise ParameterError(f"uniform needs finite low < high (got {low!r}, {high!r})")
    return Distribution("uniform", (float(low), float(high)))


def loguniform(low: float, high: float) -> Distribution:
    """Log-uniform in [low, high), 0 < low < high."""
    if not (np.isfinite(high) and 0 < low < high):
        raise ParameterError(f"loguniform needs 0 < low < high (got {low!r}, {high!r})")
    return Distribution("loguniform", (float(low), float(high)))


def normal(mean: float, std: float) -> Distribution:
    """Normal with the given mean and standard deviation (> 0)."""
    if not (np.isfinite(mean) and np.isfinite(std) and std > 0):
        raise ParameterError(f"normal needs a finite mean and std > 0 (got {mean!r}, {std!r})")
    return Distribution("normal", (float(mean), float(std)))


def integers(low: int, high: int) -> Distribution:
    """Integers in [low, high) (e.g. seeds)."""
    if int(low) >= int(high):
        raise ParameterError(f"integers needs low < high (got {low!r}, {high!r})")
    return Distribution("integers", (int(low), int(high)))


def choice(values: Sequence[Any]) -> Distribution:
    """One of ``values``, equally likely."""
    if len(values) == 0:
        raise ParameterError("choice needs at least one value")
    return Distribution("choice", (tuple(values),))


def _plan(parameters: Any, runs: int | None, seed: int) -> list[dict[str, Any]]:
    """The list of runs (parameter dicts) from a grid, random draws or an explicit list."""
    if isinstance(parameters, Mapping):
        if not parameters:
            raise ParameterError("parameters must name at least one parameter")
        rand = {k: v for k, v in parameters.items() if isinstance(v, Distribution) or callable(v)}
        if rand:
            if runs is None or not isinstance(runs, int) or runs < 1:
                raise ParameterError(f"random draws need runs = a positive integer (got runs={runs!r})")
            check_runs(runs)
            rng = np.random.default_rng(seed)
            out = []
            for _ in range(runs):
                row = {}
                for k, v in parameters.items():
                    if isinstance(v, Distribution):
                        row[k] = v.draw(rng)
                    elif callable(v):
                        row[k] = v(rng)
                    else:
                        row[k] = v
                out.append(row)
            return out
        names = list(parameters)
        values = []
        for k in names:
            v = parameters[k]
            if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
                v = [v]
            v = list(v)
            if not v:
                raise ParameterError(f"parameters[{k!r}] must list at least one value")
            values.append(v)
        check_runs(int(np.prod([len(v) for v in values], dtype=float)) if values else 1, "the grid's runs")
        out = [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]
        if runs is not None and runs != len(out):
            raise ParameterError(f"runs={runs} does not match the grid's {len(out)} runs (leave runs unset)")
        return out
    if isinstance(parameters, Sequence) and parameters and all(isinstance(p, Mapping) for p in parameters):
        return [dict(p) for p in parameters]
    raise ParameterError(
        "parameters must be a dict of name -> values (grid) or -> Distribution (random, with runs=N), "
        f"or a list of dicts (got {type(parameters).__name__})"
    )
