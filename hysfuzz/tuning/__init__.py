"""Tune a controller live: sliders, design checks and figures updated on every change (:func:`tune`).

``hysfuzz.tune(scenario)`` returns a :class:`Tuner`; in a notebook its panel (ipywidgets, the ``tune`` extra)
has a slider per design parameter, the design checks, the figures and the metrics, all updated as a slider
moves. :mod:`hysfuzz.tuning.engine` holds what the tuner computes without any widget; matplotlib and ipywidgets
are imported only by this package (ipywidgets only when a panel is built), never by ``import hysfuzz``.
"""

from __future__ import annotations

from .tuner import Tuner, tune, widget_support

__all__ = ["Tuner", "tune", "widget_support"]
