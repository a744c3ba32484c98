"""Identification of the plant (1) and its hysteresis from a logged experiment: :func:`identify`.

- :mod:`~hysfuzz.identification.data`: the log (``t, u, y[, x2, ...]``), checked (:func:`as_log`, :func:`load_log`);
- :mod:`~hysfuzz.identification.unknowns`: the unknowns by name (the sweep's names, the hysteresis's parameters,
  ``x0[i]``, ``omega0``) and the scenario with the estimates (:func:`identified_scenario`);
- :mod:`~hysfuzz.identification.core`: output-error fit by multiple shooting and IPOPT, the statistics;
- :mod:`~hysfuzz.identification.output`: the folder ``hysfuzz identify --out`` writes (report, figures,
  ``identified.py``);
- :mod:`~hysfuzz.identification.fit_plots`: its figures (fit, residuals, identified loop).
"""

from .core import IdentificationResult, identify, ljung_box, nrmse
from .data import LogData, as_log, load_log
from .unknowns import identified_scenario

__all__ = ["IdentificationResult", "LogData", "as_log", "identified_scenario", "identify", "ljung_box", "load_log",
           "nrmse"]
