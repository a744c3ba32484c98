"""The tuner's figure: y with y_m, u, e1 and the hysteresis loop, drawn once by :mod:`hysfuzz.plots` and then
updated in place (the lines' data replaced), rendered to PNG for the panel.

A full draw of the four axes (ticks, labels, legend) costs about 0.15 s of CPU here, more than the run itself,
so :meth:`TuneFigure.png` draws everything but the runs' lines only when an axis' limits change (they follow
the data with a margin and change only when the data leave them or shrink to less than half of them) and
otherwise restores that background and draws the lines on it (Agg blitting).
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..plots import plot_control, plot_error, plot_loop, plot_tracking
from ..simulation import SimulationResult

__all__ = ["TuneFigure"]


class TuneFigure:
    """Four axes of one figure: the current design's run, and an overlay run (hidden until one is given).

    ``lines[name]`` holds, for ``name`` in ``("y", "u", "e", "loop")``, the pair (design line, overlay line);
    ``reference`` the y_m line. :meth:`update` replaces their data with a run's signals, nothing else.
    """

    def __init__(self, result: SimulationResult, *, dpi: int = 80) -> None:
        self.figure = Figure(figsize=(10.0, 6.0), dpi=dpi, layout="constrained")
        FigureCanvasAgg(self.figure)
        (a_y, a_u), (a_e, a_w) = self.figure.subplots(2, 2)
        two, labels = (result, result), ["design", "overlay"]
        plot_tracking(*two, labels=labels, ax=a_y, title="output $y$ and reference $y_m$")
        plot_control(*two, labels=labels, ax=a_u, title="control input $u$")
        plot_error(*two, labels=labels, ax=a_e, title="tracking error $e_1$")
        plot_loop(*two, labels=labels, ax=a_w, title="hysteresis loop $w(u)$")
        for ax in (a_u, a_e, a_w):
            ax.legend().set_visible(False)
        self.axes = {"y": a_y, "u": a_u, "e": a_e, "loop": a_w}
        self.reference = a_y.lines[0]
        self.lines = {"y": (a_y.lines[1], a_y.lines[2]), "u": (a_u.lines[0], a_u.lines[1]),
                      "e": (a_e.lines[0], a_e.lines[1]), "loop": (a_w.lines[0], a_w.lines[1])}
        self._background = None
        self.set_overlay(None)
        self.figure.canvas.draw()  # the layout once (constrained layout is kept for the later draws)
        self.figure.set_layout_engine("none")
        for ax in self.axes.values():
            ax.set_autoscale_on(False)  # the limits are set by _limits

    @staticmethod
    def _data(r: SimulationResult) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {"y": (r.t, r.y), "u": (r.t, r.u), "e": (r.t, r.e), "loop": (r.u, r.omega)}

    def _dynamic(self, name: str) -> list:
        return ([self.reference] if name == "y" else []) + list(self.lines[name])

    def _limits(self) -> bool:
        """Set every axis' limits to the visible lines' data plus a 5 % margin where the data left them or fill
        less than half of them; True if any changed."""
        changed = False
        for nm, ax in self.axes.items():
            lines = [ln for ln in self._dynamic(nm) if ln.get_visible()]
            for i, (get, put) in enumerate(((ax.get_xlim, ax.set_xlim), (ax.get_ylim, ax.set_ylim))):
                d = np.concatenate([np.asarray(ln.get_data()[i], dtype=float) for ln in lines])
                d = d[np.isfinite(d)]
                if d.size == 0:
                    continue
                lo, hi = float(d.min()), float(d.max())
                vlo, vhi = get()
                if vlo <= lo and hi <= vhi and hi - lo >= 0.5 * (vhi - vlo):
                    continue
                pad = 0.05 * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1.0)
                put(lo - pad, hi + pad)
                changed = True
        return changed

    def _rescale(self) -> None:
        if self._limits():
            self._background = None

    def update(self, result: SimulationResult) -> None:
        """Draw ``result`` as the design's run (and its y_m)."""
        for nm, (x, y) in self._data(result).items():
            self.lines[nm][0].set_data(x, y)
        self.reference.set_data(result.t, result.y_ref)
        self._rescale()

    def set_overlay(self, result: SimulationResult | None, label: str = "overlay") -> None:
        """Draw ``result`` as the overlay (None hides it); the legend is made again only when it changes."""
        legend = (result is not None, label)
        for nm, pair in self.lines.items():
            line = pair[1]
            line.set_visible(result is not None)
            if result is not None:
                line.set_data(*self._data(result)[nm])
            line.set_label(label)
        if legend != getattr(self, "_legend", None):
            self._legend = legend
            ax = self.axes["y"]
            handles = [self.reference, self.lines["y"][0]] + ([self.lines["y"][1]] if result is not None else [])
            ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                      fontsize="small")
            self._background = None
        self._rescale()

    def png(self) -> bytes:
        """The figure as PNG bytes: the background drawn again only when it changed (module docstring)."""
        from PIL import Image

        canvas = self.figure.canvas
        dynamic = [ln for nm in self.axes for ln in self._dynamic(nm)]
        if self._background is None:
            shown = [ln.get_visible() for ln in dynamic]
            for ln in dynamic:
                ln.set_visible(False)
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.figure.bbox)
            for ln, v in zip(dynamic, shown, strict=True):
                ln.set_visible(v)
        else:
            canvas.restore_region(self._background)
        for nm, ax in self.axes.items():
            for ln in self._dynamic(nm):
                if ln.get_visible():
                    ax.draw_artist(ln)
        buf = io.BytesIO()
        Image.fromarray(np.asarray(canvas.buffer_rgba())).save(buf, format="png", compress_level=1)
        return buf.getvalue()
