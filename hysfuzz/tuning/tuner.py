"""The :class:`Tuner`: one design of a controller, its run, checks and figure, moved by sliders or :meth:`set`."""

from __future__ import annotations

import base64
import html
import math
import os
import pprint
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import examples
from .._io import atomic_write
from ..errors import HysfuzzError, ParameterError
from ..scenario import Scenario
from ..scenario_loader import is_example, load_scenario
from ..simulation import SimulationResult, simulate
from ..sweeps.params import jsonable
from .engine import Coalescer, FastLoop, Knob, apply_design, design_checks, knobs, split_values
from .figure import TuneFigure

__all__ = ["Tuner", "tune", "widget_support"]

#: the metrics shown first, with their labels; the others of SimulationResult.metrics() follow by their names
_FIRST = {"mse": "MSE (34)", "mse_after": "MSE after 1 s"}
_SKIP = ("after",)


def widget_support() -> str | None:
    """None when ipywidgets can build the panel, else the one-line reason why not."""
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return "ipywidgets is not installed (pip install 'hysfuzz[tune]'), so this is a static figure"
    return None


#: the line shown above the static figure where a front end draws no widgets (nbconvert, GitHub, a terminal)
NO_FRONT_END = ("A static figure: this front end does not display Jupyter widgets (open the notebook in JupyterLab, "
                "Notebook 7 or VS Code for the sliders)")


class Tuner:
    """A design of ``scenario``'s controller ``controller`` that sliders (or :meth:`set`) move, run on each change.

    Built by :func:`tune`; see there. Attributes: :attr:`widget` (the panel), :attr:`result` (the current
    :class:`~hysfuzz.SimulationResult`), :attr:`scenario` (the current design), :attr:`error` (the current
    refusal or failure, or None), :attr:`checks`, :attr:`figure` (the matplotlib figure the panel shows),
    :attr:`knobs` (the parameters and their ranges).
    """

    def __init__(self, scenario: Scenario | str, controller: str = "iafc", mode: str = "sampled", *,
                 dt: float = 1e-3) -> None:
        if isinstance(scenario, str):
            self._source: str | None = _spec(scenario)
            base = load_scenario(self._source)
        elif isinstance(scenario, Scenario):
            base = scenario
            self._source = scenario.name if is_example(scenario.name) and scenario == examples.get(scenario.name) \
                else None
        else:
            raise ParameterError(f"scenario must be a Scenario, an example name or FILE.py:FUNCTION (got "
                                 f"{type(scenario).__name__})")
        if mode not in ("sampled", "continuous"):
            raise ParameterError(f"mode must be 'sampled' or 'continuous' (got {mode!r})")
        self._base, self.controller, self.mode, self.dt = base, controller, mode, float(dt)
        self.knobs: list[Knob] = knobs(base, controller)
        self._values = {k.name: k.value for k in self.knobs}
        self._lock = threading.RLock()
        self._start = simulate(base, controller, mode=mode, dt=self.dt)
        self._result, self._scenario, self._error = self._start, base, None
        self._changes: dict[str, Any] = {}
        self._fields: dict[str, Any] = {}
        self.checks = design_checks(base, controller)
        self._fast: FastLoop | None = None
        if mode == "sampled":
            args = dict.fromkeys(k.name.split("[")[0] for k in self.knobs if not k.field)
            self._fast = FastLoop(base, controller, args, self.dt, reference=self._start)
        self._fig = TuneFigure(self._start)
        self._overlay = "none"
        self._overlays: dict[tuple, SimulationResult] = {}
        self._widget: Any = None
        self._parts: dict[str, Any] = {}
        self._quiet = False
        self._sent: dict[str, list[float]] = {}  # values set() gave each slider since the user last moved it
        self.last_seconds = 0.0
        self._coalescer = Coalescer(self._update)

    # -- state ------------------------------------------------------------------------------------------------
    @property
    def result(self) -> SimulationResult:
        """The run of the current (last accepted) design."""
        return self._result

    @property
    def scenario(self) -> Scenario:
        """The current (last accepted) design as a scenario."""
        return self._scenario

    @property
    def error(self) -> str | None:
        """The refusal (the constructors' or the design check's own message) or the run's failure, or None."""
        return self._error

    @property
    def values(self) -> dict[str, float]:
        """The knobs' current values (those of the last :meth:`set` or slider move, accepted or not)."""
        return dict(self._values)

    @property
    def figure(self) -> Any:
        """The matplotlib figure the panel shows (updated in place)."""
        return self._fig.figure

    def png(self) -> bytes:
        """The panel's figure as PNG bytes (what a front end without widgets shows)."""
        with self._lock:
            return self._fig.png()

    @property
    def fast(self) -> bool:
        """True when sampled runs go through the compiled template (:class:`~hysfuzz.tuning.engine.FastLoop`)."""
        return self._fast is not None and self._fast.ok

    # -- changes ----------------------------------------------------------------------------------------------
    def _normalise(self, values: dict[str, Any]) -> dict[str, float]:
        names = {k.name for k in self.knobs}
        out: dict[str, float] = {}
        for key, v in values.items():
            vec = [k for k in names if k.startswith(f"{key}[")]
            if key not in names and vec:
                a = np.atleast_1d(np.asarray(v, dtype=float))
                if a.size != len(vec):
                    raise ParameterError(f"{key} must have {len(vec)} entries (got {a.size})")
                out.update({f"{key}[{i}]": float(x) for i, x in enumerate(a)})
            elif key in names:
                out[key] = float(v)
            else:
                raise ParameterError(f"tune has no parameter {key!r}; its parameters: "
                                     f"{', '.join(k.name for k in self.knobs)} (and {', '.join(self._vectors())} "
                                     "as whole vectors)")
        return out

    def _vectors(self) -> list[str]:
        return list(dict.fromkeys(k.name.split("[")[0] for k in self.knobs if "[" in k.name))

    def set(self, **values: Any) -> Tuner:
        """Change parameters as the sliders do and run the design (here, before returning).

        Keys are the knobs' names (``gamma1``, ``gamma2``, ``Q``, ``k[0]`` or ``k`` as a whole vector,
        ``direction_band``, ``T``, ``u_max``; the ABC's ``c``, ``gamma``, ``Gamma``, ``eta``). A value the
        design refuses sets :attr:`error` to the refusal's message and keeps the last valid result.
        """
        vals = self._normalise(values)
        self._values.update(vals)
        if self._widget is not None:
            self._quiet = True
            try:
                for nm, v in vals.items():
                    s = self._parts["sliders"][nm]
                    s.value = min(max(v, s.min if not _is_log(s) else 10 ** s.min), s.max if not _is_log(s)
                                  else 10 ** s.max)
                    self._sent.setdefault(nm, []).append(s.value)
            finally:
                self._quiet = False
        self._update(dict(self._values))
        return self

    def _on_slider(self, name: str, change: dict) -> None:
        if self._quiet:
            return
        new = float(change["new"])
        slider = self._parts["sliders"][name]
        sent = self._sent.get(name, ())
        if any(_close(new, v) or _close(new, _snap(slider, v)) for v in sent):
            # the front end's echo of a value set() gave, snapped to its slider's grid (it may arrive after a later
            # set(), between cells): not a move of the user's; the value set() gave stays, and the slider shows it
            # again when the echo is of an earlier one
            if not (_close(new, sent[-1]) or _close(new, _snap(slider, sent[-1]))):
                self._quiet = True
                try:
                    slider.value = sent[-1]
                finally:
                    self._quiet = False
            return
        self._sent.pop(name, None)
        self._values[name] = new
        self._status("running…" + (f" ({self.mode} mode, T = {self._values.get('T', self._base.T):g} s)"
                                   if self.mode == "continuous" else ""), busy=True)
        self._coalescer.submit(dict(self._values))

    def wait(self, timeout: float = 60.0) -> bool:
        """Wait until the runs the sliders asked for are done (True) or ``timeout`` seconds pass (False)."""
        end = time.monotonic() + timeout
        while self._coalescer.busy:
            if time.monotonic() > end:
                return False
            time.sleep(0.005)
        return True

    def _update(self, values: dict[str, float]) -> None:
        """Build, check and run the design of ``values``; draw it (the one path of sliders and :meth:`set`)."""
        with self._lock:
            t0 = time.perf_counter()
            start = {k.name: k.value for k in self.knobs}
            moved = {k: v for k, v in values.items() if v != start[k]}
            try:
                changes, fields = split_values(self._base, self.controller, moved)
                sc = apply_design(self._base, self.controller, changes, fields)
                checks = design_checks(sc, self.controller)
                res = self._run(sc)
            except (HysfuzzError, RuntimeError, ValueError, TypeError, ArithmeticError) as exc:
                # a refusal (the constructors' or the design check's own message), a failed run (with its hint);
                # anything else from CasADi or numpy shows by its type and message, never as a traceback
                msg = " ".join(str(exc).split())
                self._error = msg if isinstance(exc, HysfuzzError) else f"{type(exc).__name__}: {msg}"
                hint = getattr(exc, "hint", None)
                if hint and " ".join(str(hint).split()) not in self._error:
                    self._error += f" ({hint})"
                self._refresh(time.perf_counter() - t0)
                return
            self._scenario, self._result, self.checks, self._error = sc, res, checks, None
            self._changes, self._fields = changes, fields
            self._fig.update(res)
            self._draw_overlay()
            self._refresh(time.perf_counter() - t0)

    def _run(self, sc: Scenario) -> SimulationResult:
        if self._fast is not None and self._fast.matches(sc):
            res = self._fast.run(sc)
            if res is not None:
                res.scenario = sc.name
                return res
        return simulate(sc, self.controller, mode=self.mode, dt=self.dt)

    # -- overlay ----------------------------------------------------------------------------------------------
    @property
    def overlays(self) -> list[str]:
        """What can be overlaid: ``"none"``, ``"start"`` (the run the tuner started from), the other controllers."""
        return ["none", "start", *[nm for nm in self._base.controllers if nm != self.controller]]

    def overlay(self, what: str) -> Tuner:
        """Overlay ``what`` (one of :attr:`overlays`) on the figure."""
        if what not in self.overlays:
            raise ParameterError(f"overlay must be one of {self.overlays} (got {what!r})")
        toggle = self._parts.get("overlay")
        if toggle is not None and toggle.value != what:
            toggle.value = what  # its observer comes back here with the same value
            return self
        with self._lock:
            self._overlay = what
            try:
                self._draw_overlay()
            except HysfuzzError as exc:
                self._overlay, self._error = "none", " ".join(str(exc).split())
                self._draw_overlay()
            self._refresh(0.0)
        return self

    def _overlay_result(self) -> SimulationResult | None:
        if self._overlay == "none":
            return None
        if self._overlay == "start":
            return self._start
        sc = self._scenario
        key = (self._overlay, sc.T, sc.u_max)
        if key not in self._overlays:
            self._overlays[key] = simulate(sc, self._overlay, mode=self.mode, dt=self.dt)
        return self._overlays[key]

    def _draw_overlay(self) -> None:
        res = self._overlay_result()
        self._fig.set_overlay(res, {"start": "start"}.get(self._overlay, self._overlay.upper()))

    # -- output -----------------------------------------------------------------------------------------------
    def metrics(self) -> dict[str, float | None]:
        """The current run's :meth:`~hysfuzz.SimulationResult.metrics` (whatever it returns)."""
        return self._result.metrics()

    def _metrics_html(self) -> str:
        now, first = self._result.metrics(), self._start.metrics()
        keys = [k for k in _FIRST if k in now] + [k for k in now if k not in _FIRST and k not in _SKIP]
        rows = "".join(f"<tr><td>{html.escape(_FIRST.get(k, k))}</td><td class='now'>{_num(now[k])}</td>"
                       f"<td>{_num(first.get(k))}</td></tr>" for k in keys)
        return (f"<table class='hysfuzz-tune-metrics'><tr><th></th><th>design</th><th>start</th></tr>{rows}"
                "</table>")

    def _checks_html(self) -> str:
        mark = {True: "&#10003;", False: "&#10007;", None: "&#8226;"}
        color = {True: "green", False: "#b00", None: "#777"}
        out = []
        if self._error:
            out.append(f"<p class='hysfuzz-tune-error' style='color:#b00'><b>refused:</b> "
                       f"{html.escape(self._error)}</p>")
        out += [f"<div style='color:{color[ok]}'>{mark[ok]} <b>{html.escape(nm)}</b>: {html.escape(msg)}</div>"
                for nm, ok, msg in self.checks]
        return "".join(out)

    def _status(self, text: str, busy: bool = False) -> None:
        w = self._parts.get("status")
        if w is not None:
            w.value = f"<span style='color:{'#b60' if busy else '#555'}'>{html.escape(text)}</span>"

    def _refresh(self, seconds: float) -> None:
        self.last_seconds = seconds
        if self._widget is None:
            return
        self._parts["image"].value = self._fig.png()
        self._parts["metrics"].value = self._metrics_html()
        self._parts["checks"].value = self._checks_html()
        how = "compiled template" if self._fast is not None and self._fast.matches(self._scenario) else "simulate()"
        dropped = self._coalescer.dropped
        if self._coalescer.pending:
            self._status("running… (the slider's latest position)", busy=True)
            return
        self._status(f"{self.mode} run and figure in {1000 * seconds:.0f} ms ({how})"
                     + (f"; {dropped} intermediate slider positions dropped" if dropped else ""))

    @property
    def widget(self) -> Any:
        """The panel (ipywidgets): sliders, overlay toggle, figure, metrics, checks, status; built on first use."""
        if self._widget is None:
            why = widget_support()
            if why is not None:
                raise HysfuzzError(why)
            self._widget = self._build_widget()
            self._refresh(self.last_seconds)
        return self._widget

    def _build_widget(self) -> Any:
        import ipywidgets as W

        sliders = {}
        style = {"description_width": "70px"}
        layout = W.Layout(width="380px")
        for k in self.knobs:
            common = dict(description=k.label, continuous_update=True, readout_format=".4g", style=style,
                          layout=layout)
            shown = min(max(self._values[k.name], k.lo), k.hi)
            if k.log:
                s = W.FloatLogSlider(value=shown, base=10, min=math.log10(k.lo), max=math.log10(k.hi), step=k.step,
                                     **common)
            else:
                s = W.FloatSlider(value=shown, min=k.lo, max=k.hi, step=k.step, **common)
            s.add_class(f"hysfuzz-tune-{k.name.replace('[', '').replace(']', '')}")
            s.observe(lambda ch, nm=k.name: self._on_slider(nm, ch), names="value")
            sliders[k.name] = s
            self._sent[k.name] = [self._values[k.name]]  # a front end's echo of the initial value is no move
        toggle = W.ToggleButtons(options=self.overlays, value=self._overlay, description="overlay",
                                 style={**style, "button_width": "70px"})
        toggle.observe(lambda ch: self.overlay(ch["new"]), names="value")
        image = W.Image(format="png")
        image.add_class("hysfuzz-tune-figure")
        metrics, checks, status = W.HTML(), W.HTML(layout=W.Layout(width="560px")), W.HTML()
        metrics.add_class("hysfuzz-tune-metrics")
        checks.add_class("hysfuzz-tune-checks")
        status.add_class("hysfuzz-tune-status")
        self._parts = {"sliders": sliders, "image": image, "metrics": metrics, "checks": checks, "status": status,
                       "overlay": toggle}
        title = W.HTML(f"<b>{html.escape(self._base.name)} / {html.escape(self.controller)}</b>, {self.mode} mode")
        controls = W.VBox([title, *sliders.values(), toggle, status], layout=W.Layout(width="390px"))
        image.layout = W.Layout(width="680px")
        wrap = W.Layout(flex_flow="row wrap")
        return W.VBox([W.HBox([controls, image], layout=wrap), W.HBox([metrics, checks], layout=wrap)])

    def _repr_mimebundle_(self, include: Any = None, exclude: Any = None) -> dict[str, Any]:
        png = self.png()
        why = widget_support()
        text = f"<hysfuzz Tuner of {self._base.name} / {self.controller}, MSE {self._result.mse():.4e}>"
        static = (f"<p><em>{html.escape(why or NO_FRONT_END)}.</em></p><img src='data:image/png;base64,"
                  f"{base64.b64encode(png).decode()}'/>{self._metrics_html()}")
        if why is not None:
            return {"text/plain": f"{text}\n{why}", "text/html": static, "image/png": png}
        data = dict(self.widget._repr_mimebundle_(include=include, exclude=exclude) or {})
        data.setdefault("text/plain", text)
        data["text/html"] = static
        return data

    # -- files ------------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write the current design as a Python scenario file whose ``build()`` every verb runs.

        ``hysfuzz run FILE.py:build --mode sampled`` gives this tuner's MSE. The file rebuilds the scenario
        the tuner started from (an example name or your ``FILE.py:FUNCTION``) and applies the changed
        arguments and fields with :func:`hysfuzz.tuning.engine.apply_design`, the tuner's own construction path.

        Raises
        ------
        ParameterError
            When the tuner was given a Scenario object it cannot name (tune it by its ``FILE.py:FUNCTION``).
        OutputExistsError
            When ``path`` exists and ``force`` is False.
        """
        if self._source is None:
            raise ParameterError(
                f"save needs to know how to rebuild {self._base.name!r}: give tune() the scenario as an example "
                "name or as FILE.py:FUNCTION (a Scenario object built in this session has no file to point to)")
        path = Path(path)
        if path.suffix != ".py":
            raise ParameterError(f"path must end in .py (got {str(path)!r})")
        with self._lock:
            changes, fields = jsonable(self._changes), jsonable(self._fields)
        text = _SAVED.format(source=self._source, controller=self.controller, name=path.name,
                             changes=pprint.pformat(changes, width=100), fields=pprint.pformat(fields, width=100),
                             mse=self._result.mse(), mode=self.mode)
        return atomic_write(path, lambda fh: fh.write(text), binary=False, force=force)

    def codegen(self, out: str | os.PathLike, **kwargs: Any) -> Any:
        """Export the current design's controller as C (:func:`hysfuzz.codegen.export`, sample time ``dt``)."""
        from ..codegen import export

        with self._lock:
            sc = self._scenario
        return export(sc.controller(self.controller), out, self.dt, scenario=sc, **kwargs)


_SAVED = '''"""A design saved by hysfuzz.tune: {source} with its {controller} tuned ({mode} MSE {mse:.6e}).

Every verb runs it: hysfuzz run {name}:build --mode {mode}, hysfuzz design --scenario {name}:build,
hysfuzz codegen {name}:build, hysfuzz sweep {name}:build ...
"""

from hysfuzz.scenario_loader import load_scenario
from hysfuzz.tuning.engine import apply_design

SOURCE = {source!r}
CONTROLLER = {controller!r}
#: the controller's constructor arguments the tuner changed (Controller.replace)
CHANGES = {changes}
#: the scenario fields the tuner changed (Scenario.replace)
FIELDS = {fields}


def build():
    """SOURCE with CHANGES and FIELDS: the tuner's construction path."""
    return apply_design(load_scenario(SOURCE), CONTROLLER, CHANGES, FIELDS)
'''


def _spec(spec: str) -> str:
    """A scenario spec that names the same file from any folder (a ``FILE.py`` made absolute)."""
    path, sep, func = spec.partition(":")
    return os.path.abspath(path) + sep + func if path.endswith(".py") else spec


def _is_log(s: Any) -> bool:
    return type(s).__name__ == "FloatLogSlider"


def _snap(s: Any, v: float) -> float:
    """``v`` on the grid of slider ``s`` (steps of ``s.step`` from ``s.min``, in log10 for a log slider)."""
    if _is_log(s):
        if v <= 0:
            return v
        return float(s.base ** (s.min + round((math.log(v, s.base) - s.min) / s.step) * s.step))
    return float(s.min + round((v - s.min) / s.step) * s.step)


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _num(v: Any) -> str:
    return "-" if v is None else f"{v:.4g}"


def tune(scenario: Scenario | str, controller: str = "iafc", mode: str = "sampled", *, dt: float = 1e-3) -> Tuner:
    """A :class:`Tuner` of ``scenario``'s controller: sliders, live design checks and figures (``tuner.widget``).

    Parameters
    ----------
    scenario : Scenario or str
        The scenario, or its name: ``"example1"`` ... or your ``"FILE.py:FUNCTION"`` (needed by
        :meth:`Tuner.save` to write a file that rebuilds it; an example passed as a Scenario is recognised).
    controller : str
        The controller to tune: an IAFC (k, q of Q = q I, gamma1, gamma2, the direction band) or an ABC (its
        gains); the scenario's T and u_max too.
    mode : {"sampled", "continuous"}
        The simulation mode of every run (:func:`hysfuzz.simulate`); the sampled mode of example 1 runs and
        redraws in well under 150 ms (``benchmarks/tune_latency.py``).
    dt : float
        Sample time (sampled) or output step (continuous), s.

    Returns
    -------
    Tuner
        Displayed in a notebook, the panel; without a widget front end, a static figure and why.
    """
    return Tuner(scenario, controller, mode, dt=dt)
