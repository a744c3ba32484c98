"""hysfuzz: adaptive fuzzy control of nonlinear systems with backlash-like hysteresis.

The package follows the block diagram of the paper (Figs 1 and 3); imports flow one way:

hysteresis -> plant -> fuzzy approximators -> controllers -> closed-loop simulation -> analysis,
reproduction, code generation.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from . import codegen, design, examples, interop, simulation, sweeps
from .controllers import IAFC, AdaptiveBackstepping, Controller, FeedForwardCompensated, Modification, Projection
from .design import Design, check_hurwitz, companion, gains_from_poles, lyapunov_P
from .errors import DesignError, HysfuzzError, ImmutableError, OutputExistsError, ParameterError, SimulationError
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
from .plant import Plant
from .reference import Reference, sinusoid
from .scenario import Scenario
from .simulation import SimulationResult, simulate
from .sweeps import SweepResult, sweep


def __getattr__(name: str):
    # hysfuzz.tune on first use: the tuner's package (matplotlib; ipywidgets for its panel) is not imported by
    # ``import hysfuzz``
    if name == "tune":
        from .tuning import tune

        return tune
    raise AttributeError(f"module 'hysfuzz' has no attribute {name!r}")


try:
    __version__ = version("hysfuzz")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.1.0"

__all__ = [
    "AdaptiveBackstepping", "Backlash", "BacklashLike", "BoucWen", "Controller", "DeadZone", "Design", "DesignError",
    "FeedForwardCompensated", "FuzzyApproximator", "FuzzyBasis", "GeneralizedDuhem", "HysfuzzError",
    "HysteresisModel", "IAFC", "ImmutableError", "Modification", "OutputExistsError", "ParameterError", "Plant",
    "PrandtlIshlinskii",
    "Projection", "Reference", "Scenario", "SimulationError", "SimulationResult", "check_hurwitz", "codegen",
    "companion", "design", "examples", "interop", "gains_from_poles", "gaussian", "lyapunov_P", "simulate",
    "simulation", "sinusoid", "sweep", "sweeps", "SweepResult", "tune", "__version__",
]
