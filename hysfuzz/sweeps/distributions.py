"""Random draws of sweep parameters (:class:`Distribution` and its constructors) and the plan of runs."""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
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


#: bytes of memory a planned run takes (its parameter dict, its JSON text, its store row) at most, measured
#: roughly; a plan that would need more than half of this machine's memory is refused before it is made
_BYTES_PER_RUN = 2048


def _memory_bytes() -> int | None:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # not on this system
        return None


def check_run_count(name: str, count: int, n_params: int = 1) -> int:
    """Refuse a run count above the documented limit or whose plan does not fit in memory (ParameterError naming
    ``name``)."""
    check_runs(int(count), name)
    need = count * _BYTES_PER_RUN * max(1, n_params)
    have = _memory_bytes()
    limit = have // 2 if have else 2**40
    if need > limit:
        raise ParameterError(
            f"{name}={count} runs do not fit in memory: the plan alone needs about {need / 1e9:.3g} GB and this "
            f"machine has {(have or 0) / 1e9:.3g} GB; split the sweep into smaller ones"
        )
    return count


def _is_random(parameters: Any) -> bool:
    return isinstance(parameters, Mapping) and any(isinstance(v, Distribution) or callable(v)
                                                   for v in parameters.values())


def _describe(parameters: Any) -> Any:
    """The swept parameters as JSON (grids as their values, draws as their distributions) for the spec."""
    if not isinstance(parameters, Mapping):
        return "list"  # an explicit list of runs: the plan's hash identifies it
    out = {}
    for k, v in parameters.items():
        if isinstance(v, Distribution):
            out[k] = {"distribution": v.kind, "args": [list(a) if isinstance(a, tuple) else a for a in v.args]}
        elif callable(v):
            out[k] = {"distribution": f"callable {getattr(v, '__qualname__', type(v).__name__)}"}
        elif isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
            out[k] = [v if isinstance(v, (int, float, str, bool)) or v is None else repr(v)]
        else:
            out[k] = [x if isinstance(x, (int, float, str, bool)) or x is None else repr(x) for x in v]
    return out


#: parameters for which +inf means "none" (the actuator limits of hysfuzz.controllers.limits)
_INF_MEANS_NONE = ("u_max", "du_max")


def _check_value(name: str, v: Any) -> None:
    if name.rsplit(".", 1)[-1] in _INF_MEANS_NONE and isinstance(v, (float, np.floating)) and v == np.inf:
        return
    if isinstance(v, (float, np.floating)) and not np.isfinite(v):
        raise ParameterError(f"parameters[{name!r}] must be finite (got {float(v)})")
    if isinstance(v, (list, tuple, np.ndarray)):
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            return
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"parameters[{name!r}] must be finite (got {a.tolist()})")


def _plan(parameters: Any, runs: int | None, seed: int) -> list[dict[str, Any]]:
    """The list of runs (parameter dicts) from a grid, random draws or an explicit list; checked values."""
    if isinstance(parameters, Mapping):
        if not parameters:
            raise ParameterError("parameters must name at least one parameter")
        rand = {k: v for k, v in parameters.items() if isinstance(v, Distribution) or callable(v)}
        if rand:
            if runs is None or not isinstance(runs, (int, np.integer)) or isinstance(runs, bool) or runs < 1:
                raise ParameterError(f"random draws need runs = a positive integer (got runs={runs!r})")
            check_run_count("runs", int(runs), len(parameters))
            for k, v in parameters.items():
                if k not in rand:
                    _check_value(k, v)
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
            values.append(v if isinstance(v, Sequence) else list(v))
        check_run_count("the grid's run count", math.prod(len(v) for v in values), len(names))
        for k, v in zip(names, values, strict=True):
            if not v:
                raise ParameterError(f"parameters[{k!r}] must list at least one value")
            for x in v:
                _check_value(k, x)
            keys = [json.dumps(x, sort_keys=True, default=repr) if not isinstance(x, float) else repr(x) for x in v]
            if len(set(keys)) < len(keys):
                dup = next(x for x, kx in zip(v, keys, strict=True) if keys.count(kx) > 1)
                raise ParameterError(f"parameters[{k!r}] lists {dup!r} more than once (a degenerate grid: the same "
                                     "run twice); give distinct values")
        values = [list(v) for v in values]
        out = [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]
        if runs is not None and runs != len(out):
            raise ParameterError(f"runs={runs} does not match the grid's {len(out)} runs (leave runs unset)")
        return out
    if isinstance(parameters, Sequence) and parameters and all(isinstance(p, Mapping) for p in parameters):
        out = [dict(p) for p in parameters]
        for p in out:
            for k, v in p.items():
                _check_value(k, v)
        return out
    raise ParameterError(
        "parameters must be a dict of name -> values (grid) or -> Distribution (random, with runs=N), "
        f"or a list of dicts (got {type(parameters).__name__})"
    )
