"""Studies beyond the paper: how controllers designed for the backlash-like model cope with other hysteresis models.

:func:`hysteresis_study` and the models it uses (:func:`study_models`) are in :mod:`~hysfuzz.study.runs`;
the figures are in :mod:`hysfuzz.study.plots` (imported on its own, so the study itself needs no matplotlib).
"""

from __future__ import annotations

from .runs import MODEL_NAMES, HysteresisStudy, StudyRun, hysteresis_study, study_models

__all__ = ["study_models", "hysteresis_study", "HysteresisStudy", "StudyRun", "MODEL_NAMES"]
