"""Poles, zeros, DC gain and stability of a python-control LTI system (a linearised plant, say)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ParameterError

__all__ = ["linear_analysis"]


def linear_analysis(sys: Any) -> dict[str, Any]:
    """Poles, zeros, DC gain and stability of a python-control LTI system.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction

    Returns
    -------
    dict
        ``poles`` and ``zeros`` (complex arrays, sorted), ``dcgain`` (float or array; inf for an
        integrator), ``stable`` (all poles in the open left half-plane, or inside the unit circle
        for a discrete-time system) and ``discrete`` (bool).
    """
    import control  # here, not at import: python-control takes a second to import

    if not isinstance(sys, control.LTI):
        raise ParameterError(
            f"sys must be a python-control LTI system (got {type(sys).__name__})"
        )
    poles = np.sort_complex(np.asarray(sys.poles(), dtype=complex))
    zeros = np.sort_complex(np.asarray(sys.zeros(), dtype=complex))
    discrete = bool(sys.isdtime(strict=True))
    stable = bool(np.all(np.abs(poles) < 1) if discrete else np.all(poles.real < 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        dc = sys.dcgain()
    dc = float(np.real(dc)) if np.size(dc) == 1 else np.asarray(dc)
    return {"poles": poles, "zeros": zeros, "dcgain": dc, "stable": stable, "discrete": discrete}
