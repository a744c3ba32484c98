"""hysfuzz: adaptive fuzzy control of nonlinear systems with backlash-like hysteresis.

The package follows the block diagram of the paper (Figs 1 and 3); imports flow one way:

hysteresis -> plant -> fuzzy approximators -> controllers -> closed-loop simulation -> analysis,
reproduction, code generation.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: where each public name lives: imported on first use (PEP 562), so that ``import hysfuzz`` and ``hysfuzz --help``
#: start at once (CasADi, python-control, matplotlib and scipy's larger modules are loaded only by what needs them)
_LAZY: dict[str, str] = {
    **{m: f".{m}" for m in ("codegen", "design", "examples", "excitation", "identification", "interop", "simulation",
                            "sweeps")},
    **dict.fromkeys(("IAFC", "AdaptiveBackstepping", "Controller", "FeedForwardCompensated", "Modification",
                     "Projection"), ".controllers"),
    **dict.fromkeys(("Design", "check_hurwitz", "companion", "gains_from_poles", "lyapunov_P"), ".design"),
    **dict.fromkeys(("DesignError", "HysfuzzError", "ImmutableError", "OutputExistsError", "ParameterError",
                     "SimulationError"), ".errors"),
    **dict.fromkeys(("FuzzyApproximator", "FuzzyBasis", "gaussian"), ".fuzzy"),
    **dict.fromkeys(("Backlash", "BacklashLike", "BoucWen", "DeadZone", "GeneralizedDuhem", "HysteresisModel",
                     "PrandtlIshlinskii"), ".hysteresis"),
    "Plant": ".plant", "Reference": ".reference", "sinusoid": ".reference", "Scenario": ".scenario",
    "SimulationResult": ".simulation", "simulate": ".simulation", "SweepResult": ".sweeps", "sweep": ".sweeps",
    "IdentificationResult": ".identification", "identify": ".identification",
    "OpenLoopResult": ".simulation.open_loop", "simulate_open_loop": ".simulation.open_loop",
    "tune": ".tuning", "Sensor": ".estimation", "estimation": ".estimation",
}

if TYPE_CHECKING:  # the same names, for type checkers and the API docs
    from . import codegen, design, examples, excitation, identification, interop, simulation, sweeps
    from .controllers import IAFC, AdaptiveBackstepping, Controller, FeedForwardCompensated, Modification, Projection
    from .design import Design, check_hurwitz, companion, gains_from_poles, lyapunov_P
    from .errors import DesignError, HysfuzzError, ImmutableError, OutputExistsError, ParameterError, SimulationError
    from .estimation import Sensor
    from .fuzzy import FuzzyApproximator, FuzzyBasis, gaussian
    from .hysteresis import (
        Backlash,
        BacklashLike,
        BoucWen,
        DeadZone,
        GeneralizedDuhem,
        HysteresisModel,
        PrandtlIshlinskii,
    )
    from .identification import IdentificationResult, identify
    from .plant import Plant
    from .reference import Reference, sinusoid
    from .scenario import Scenario
    from .simulation import SimulationResult, simulate
    from .simulation.open_loop import OpenLoopResult, simulate_open_loop
    from .sweeps import SweepResult, sweep
    from .tuning import tune

    __version__: str


def __getattr__(name: str) -> Any:
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value: Any = version("hysfuzz")
        except PackageNotFoundError:  # running from a source tree without installation
            value = "0.1.0"
    elif name in _LAZY:
        module = importlib.import_module(_LAZY[name], __name__)
        value = module if _LAZY[name] == f".{name}" else getattr(module, name)
    elif not name.startswith("_"):  # any subpackage or module: hysfuzz.hysteresis, hysfuzz.plots, ...
        try:
            value = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module 'hysfuzz' has no attribute {name!r}") from None
    else:
        raise AttributeError(f"module 'hysfuzz' has no attribute {name!r}")
    globals()[name] = value  # once: later lookups do not come here
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "AdaptiveBackstepping", "Backlash", "BacklashLike", "BoucWen", "Controller", "DeadZone", "Design", "DesignError",
    "FeedForwardCompensated", "FuzzyApproximator", "FuzzyBasis", "GeneralizedDuhem", "HysfuzzError",
    "HysteresisModel", "IAFC", "ImmutableError", "Modification", "OutputExistsError", "ParameterError", "Plant",
    "PrandtlIshlinskii",
    "Projection", "Reference", "Scenario", "SimulationError", "SimulationResult", "check_hurwitz", "codegen",
    "companion", "design", "examples", "interop", "gains_from_poles", "gaussian", "lyapunov_P", "simulate",
    "simulation", "sinusoid", "sweep", "sweeps", "SweepResult", "tune", "__version__",
    "excitation", "identification", "identify", "IdentificationResult", "OpenLoopResult", "simulate_open_loop",
    "Sensor", "estimation",
]
