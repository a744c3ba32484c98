"""What ``hysfuzz identify --out DIR`` writes, and the figures of an identification.

``DIR/report.json`` (:meth:`IdentificationResult.report`), ``DIR/fit.png`` (measured and simulated y, the
validation segment shaded), ``DIR/residuals.png`` (the output error and its autocorrelation with the 95 % band),
``DIR/loop.png`` (the identified hysteresis loop w(u) along the log) and ``DIR/identified.py``, whose ``build()``
returns the scenario with the estimates (:func:`hysfuzz.identification.identified_scenario`). The folder is
built in a staging folder and moved into place complete (:func:`hysfuzz._preflight.staged_folder`); nothing is
written when the identification fails.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from .._io import atomic_write, dumps
from .._preflight import staged_folder
from ..study.plots import save_figure
from .core import IdentificationResult
from .fit_plots import plot_fit, plot_identified_loop, plot_residuals

__all__ = ["plot_fit", "plot_residuals", "plot_identified_loop", "write_identification", "FILES"]

#: the files of an identification folder
FILES = ("report.json", "fit.png", "residuals.png", "loop.png", "identified.py")


def _identified_py(res: IdentificationResult, spec: str) -> str:
    val = "n/a" if res.nrmse_validation is None else f"{res.nrmse_validation:.4g}"
    est = ",\n".join(f"    {n!r}: {v!r}" for n, v in res.estimates.items())
    return f'''"""The scenario identified by ``hysfuzz identify`` from {spec}: build() returns it with the estimates.

Run it with every verb: ``hysfuzz run identified.py:build``, ``hysfuzz design --scenario identified.py:build``.
The fit: NRMSE {res.nrmse:.4g} (estimation), {val} (validation); see report.json.
"""

from hysfuzz.identification import identified_scenario

#: the scenario the estimates apply to
SOURCE = {spec!r}
#: the estimates (report.json has their standard errors)
ESTIMATES = {{
{est},
}}


def build():
    """The scenario of SOURCE with ESTIMATES (hysfuzz.identification.identified_scenario)."""
    return identified_scenario(SOURCE, ESTIMATES)
'''


def write_identification(res: IdentificationResult, out: str | os.PathLike, spec: str, *,
                         force: bool = False) -> dict[str, Path]:
    """Write the identification folder ``out`` (module docstring), staged and moved into place complete.

    ``spec`` is the scenario as ``identified.py`` should load it again (an example name, or ``FILE.py:FUNCTION``
    with an absolute path).
    """
    text = _identified_py(res, spec)
    report = dumps(res.report(), indent=1) + "\n"
    figures: dict[str, Any] = {"fit.png": plot_fit, "residuals.png": plot_residuals, "loop.png": plot_identified_loop}
    with staged_folder(out, name="--out", force=force, replace=True) as st:
        target = st.target
        atomic_write(st.path(target / "report.json"), lambda fh: fh.write(report), binary=False)
        atomic_write(st.path(target / "identified.py"), lambda fh: fh.write(text), binary=False)
        for name, fn in figures.items():
            save_figure(fn(res), st.path(target / name), force=True)
    return {name: Path(target) / name for name in FILES}
