"""The result of one closed-loop run (:class:`SimulationResult`) and the check of an output grid."""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write, dumps, refuse_existing
from .._preflight import check_file, os_error
from .._validate import finite_vector
from ..errors import HysfuzzError, OutputError, ParameterError
from .effort import effort

__all__ = ["SimulationResult", "check_grid"]


@dataclass
class SimulationResult:
    """One closed-loop run: time series on the output grid, parameter histories and metrics.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time (s).
    x : ndarray, shape (N, n)
        Plant state.
    u : ndarray, shape (N,)
        The hysteresis input (continuous mode: the actuator state; sampled mode: the value held from t_k).
    u_cmd : ndarray, shape (N,)
        The controller's command (equal to ``u`` in sampled mode).
    s : ndarray, shape (N,)
        The controller's sgn(du/dt).
    omega : ndarray, shape (N,)
        Hysteresis output w (units of w).
    r : ndarray, shape (N, n + 1)
        Reference and its derivatives.
    z : ndarray, shape (N, n_z)
        Controller state (adaptive parameters); :attr:`params` splits it by name.
    diagnostics : dict of str to ndarray
        Controller signals (IAFC: ``f_hat``, ``g_hat``, ``ePb``, ``u_iafc``); with output feedback, computed on
        the estimate the controller reads.
    x_hat : ndarray, shape (N, n), or None
        Output feedback (``docs/output-feedback.md``): the estimate of x the controller consumed at each sample
        (saturated as handed to it); None when the controller read the whole state.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_cmd: np.ndarray
    s: np.ndarray
    omega: np.ndarray
    r: np.ndarray
    z: np.ndarray
    diagnostics: dict[str, np.ndarray]
    blocks: dict[str, int]
    scenario: str = ""
    controller: str = ""
    mode: str = ""
    settings: dict[str, Any] = field(default_factory=dict)
    wall_s: float = float("nan")
    status: str = "ok"
    message: str = ""
    x_hat: np.ndarray | None = None

    # -- signals --------------------------------------------------------------------------------------------
    @property
    def y(self) -> np.ndarray:
        """Output y = x1."""
        return self.x[:, 0]

    @property
    def y_ref(self) -> np.ndarray:
        """Reference y_m."""
        return self.r[:, 0]

    @property
    def e(self) -> np.ndarray:
        """Tracking error e1 = y_m - y (paper's sign convention)."""
        return self.y_ref - self.y

    @property
    def error_vector(self) -> np.ndarray:
        """The error vector e = [e, e', ..., e^(n-1)] of (22), shape (N, n)."""
        n = self.x.shape[1]
        return self.r[:, :n] - self.x

    @property
    def estimation_rms(self) -> list[float] | None:
        r"""RMS of the estimation error :math:`\sqrt{\mathrm{mean}_k (\hat x_{k,i} - x_{k,i})^2}` of each state
        over the run (units of the states); None without output feedback."""
        if self.x_hat is None:
            return None
        return [float(v) for v in np.sqrt(np.mean((self.x_hat - self.x) ** 2, axis=0))]

    @property
    def params(self) -> dict[str, np.ndarray]:
        """Parameter histories by block name (e.g. ``theta_f``: (N, 25))."""
        out, i = {}, 0
        for nm, size in self.blocks.items():
            out[nm] = self.z[:, i : i + size]
            i += size
        return out

    def __getattr__(self, name: str) -> Any:
        # theta_f, theta_g, ... as attributes
        blocks = self.__dict__.get("blocks", {})
        if name in blocks:
            return self.params[name]
        raise AttributeError(name)

    # -- metrics --------------------------------------------------------------------------------------------
    def mse(self, after: float = 0.0, until: float | None = None) -> float:
        """Mean square tracking error (34) over the output grid points with ``after <= t <= until``."""
        mask = self.t >= after - 1e-12
        if until is not None:
            mask &= self.t <= until + 1e-12
        if not np.any(mask):
            raise ParameterError(f"no samples with {after} <= t <= {until} (the run spans 0-{self.t[-1]:g} s)")
        return float(np.mean(self.e[mask] ** 2))

    def metrics(self, after: float = 1.0, *, settling_threshold: float = 0.02) -> dict[str, float | None]:
        r"""Tracking and effort metrics of the run, JSON-ready (non-finite values are None).

        Parameters
        ----------
        after : float
            ``mse_after`` and ``max_abs_e_after`` are taken over :math:`t \ge` ``after`` (s).
        settling_threshold : float
            Band of the settling times, a fraction (``control.step_info``'s ``SettlingTimeThreshold``).

        Returns
        -------
        dict
            ``mse``: paper (34), :math:`\frac1N\sum_k e_k^2` over the whole grid; ``mse_after``: the same over
            ``t >= after``; ``iae`` :math:`\int_0^T |e|\,dt`, ``ise`` :math:`\int_0^T e^2\,dt`, ``itae``
            :math:`\int_0^T t|e|\,dt` (trapezoidal rule on the output grid; units of e times s, e^2 s, e s^2);
            ``max_abs_e``, ``max_abs_e_after``; ``settling_time`` (s), ``overshoot`` (%), ``rise_time`` (s):
            ``control.step_info`` of the output y with the final value y_m(T) (the step-response sense: they
            mean something for a step-like reference); ``e_settling_time``: the first time after which
            :math:`|e| \le` ``settling_threshold`` :math:`\max|y_m|` until the end (s; None if never);
            ``max_abs_u`` and ``max_abs_du``: :math:`\max|u|` and :math:`\max|\Delta u / \Delta t|`
            between output samples (units of u and u/s; in sampled mode u is the held value, so this is the
            largest step divided by the sample time); the control effort ``tv_u`` (units of u),
            ``reversals_per_s`` (1/s), ``rms_du`` (u/s), ``time_at_bound`` (fraction; None without a bound),
            ``mean_u2`` (u^2) and ``chattering`` (bool), defined once in :mod:`hysfuzz.simulation.effort`
            (:func:`~hysfuzz.simulation.effort.effort` on ``t``, ``u`` and the run's ``u_max``).
        """
        import control
        from scipy.integrate import trapezoid

        after = float(after)
        if not np.isfinite(after) or after < 0:
            raise ParameterError(f"after must be finite and >= 0 (got after={after!r})")
        if not (0 < settling_threshold < 1):
            raise ParameterError(f"settling_threshold must be in (0, 1) (got {settling_threshold!r})")
        t, e, ae = self.t, self.e, np.abs(self.e)
        late = t >= after - 1e-12
        out: dict[str, Any] = {
            "mse": self.mse(),
            "mse_after": self.mse(after=after) if np.any(late) else None,
            "after": after,
            "iae": float(trapezoid(ae, t)),
            "ise": float(trapezoid(e**2, t)),
            "itae": float(trapezoid(t * ae, t)),
            "max_abs_e": float(np.max(ae)),
            "max_abs_e_after": float(np.max(ae[late])) if np.any(late) else None,
        }
        try:
            info = control.step_info(self.y, t, final_output=float(self.y_ref[-1]),
                                     SettlingTimeThreshold=settling_threshold)
        except Exception:  # a degenerate response (e.g. constant) has no step information  # noqa: BLE001
            info = {}
        out["settling_time"] = info.get("SettlingTime")
        out["overshoot"] = info.get("Overshoot")
        out["rise_time"] = info.get("RiseTime")
        band = settling_threshold * float(np.max(np.abs(self.y_ref)))
        outside = np.nonzero(ae > band)[0]
        if outside.size == 0:
            out["e_settling_time"] = float(t[0])
        elif outside[-1] == t.size - 1:
            out["e_settling_time"] = None
        else:
            out["e_settling_time"] = float(t[outside[-1] + 1])
        out["max_abs_u"] = float(np.max(np.abs(self.u)))
        out["max_abs_du"] = float(np.max(np.abs(np.diff(self.u) / np.diff(t)))) if t.size > 1 else None
        for k, v in out.items():
            if v is not None:
                v = float(v)
                out[k] = v if np.isfinite(v) else None
        if t.size > 1:
            out.update(effort(t, self.u, self.u_max))
        return out

    @property
    def u_max(self) -> float | None:
        """The saturation |u| <= u_max of the run (units of u; None: none), from ``settings["limits"]``."""
        v = (self.settings.get("limits") or {}).get("u_max")
        return None if v is None else float(v)

    # -- python-control -------------------------------------------------------------------------------------
    def to_timeresponse(self) -> Any:
        """The run as a ``control.TimeResponseData`` (time last: arrays (n_signals, N)), so ``.plot()`` works.

        Outputs ``y``, ``e``, ``u``, ``w`` (the output, the tracking error, the hysteresis input and output),
        inputs ``y_m`` and its derivatives ``y_m_d1``.. ``y_m_dn``, states the plant's (by its state names)
        then the controller's (``theta_f[0]``, ...). Numbers are copied, not recomputed.
        """
        import control

        n = self.x.shape[1]
        names = self.settings.get("state_names") or [f"x{i + 1}" for i in range(n)]
        z_names = [f"{nm}[{j}]" for nm, size in self.blocks.items() for j in range(size)]
        return control.TimeResponseData(
            np.array(self.t), np.vstack([self.y, self.e, self.u, self.omega]),
            states=np.vstack([self.x.T, self.z.T]), inputs=np.array(self.r.T),
            output_labels=["y", "e", "u", "w"], state_labels=list(names) + z_names,
            input_labels=["y_m"] + [f"y_m_d{i}" for i in range(1, self.r.shape[1])],
            title=f"{self.scenario} / {self.controller} ({self.mode})", sysname=f"{self.scenario}_{self.controller}",
            plot_inputs=False, success=self.status == "ok", message=self.message or None,
        )

    def __repr__(self) -> str:
        span = f"{self.t[0]:g}-{self.t[-1]:g} s" if self.t.size else "empty"
        try:
            mse = f", mse={self.mse():.4g}" if self.t.size else ""
        except Exception:  # noqa: BLE001
            mse = ""
        return (f"SimulationResult(scenario={self.scenario!r}, controller={self.controller!r}, mode={self.mode!r}, "
                f"t={span} ({self.t.size} points), n={self.x.shape[1] if self.x.ndim == 2 else '?'}, "
                f"status={self.status!r}{mse})")

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: names, MSE (whole run and after 1 s), wall time, status."""
        return {
            "example": self.scenario, "controller": self.controller, "mode": self.mode,
            "mse": self.mse(), "mse_after_1s": self.mse(after=1.0) if self.t[-1] >= 1.0 else None,
            "wall_s": self.wall_s, "status": self.status, "T": float(self.t[-1]),
        }

    # -- files ----------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write the result to an ``.npz`` file atomically (temporary file, then rename).

        Loads back bit-identical with :meth:`load`. An existing file is not overwritten unless ``force``; a
        path without the ``.npz`` suffix gets it, and a path that is a folder is an error (give a file name).

        Raises
        ------
        OutputExistsError
            The file exists and ``force`` is False.
        OutputError
            ``path`` is a folder, under a file, or not writable (before anything is written).
        """
        path = Path(path)
        if path.is_dir():
            raise OutputError(f"path: {path} is a folder where a file goes; give a file name such as "
                              f"{path / 'result.npz'}")
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        check_file(path, name="path", force=force)
        arrays = {k: getattr(self, k) for k in ("t", "x", "u", "u_cmd", "s", "omega", "r", "z")}
        arrays.update({f"diag_{k}": v for k, v in self.diagnostics.items()})
        if self.x_hat is not None:
            arrays["x_hat"] = self.x_hat
        meta = {
            "blocks": self.blocks, "scenario": self.scenario, "controller": self.controller,
            "mode": self.mode, "settings": self.settings, "wall_s": self.wall_s, "status": self.status,
            "message": self.message, "diagnostics": list(self.diagnostics),
        }
        arrays["meta"] = np.array(dumps(meta, default=str))  # strict JSON: a missing number is null
        return atomic_write(path, lambda fh: np.savez(fh, **arrays), force=force)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SimulationResult:
        """Read a result written by :meth:`save`.

        Raises
        ------
        ParameterError
            The file is missing, not a ``.npz`` archive, damaged (truncated), or lacks the arrays and metadata
            :meth:`save` writes; the message says which and what to do.
        """
        path = Path(path)
        if not path.is_file():
            raise ParameterError(f"path must be a result file written by SimulationResult.save (got {str(path)!r}: "
                                 f"{'a folder' if path.is_dir() else 'no such file'})")
        what = "it is damaged or not a result written by SimulationResult.save; write it again with save()"
        try:
            with np.load(path, allow_pickle=False) as f:
                meta = json.loads(str(f["meta"]))
                diag = {k: f[f"diag_{k}"] for k in meta["diagnostics"]}
                return cls(
                    t=f["t"], x=f["x"], u=f["u"], u_cmd=f["u_cmd"], s=f["s"], omega=f["omega"], r=f["r"],
                    z=f["z"], diagnostics=diag, blocks=meta["blocks"], scenario=meta["scenario"],
                    controller=meta["controller"], mode=meta["mode"], settings=meta["settings"],
                    wall_s=meta["wall_s"], status=meta["status"], message=meta["message"],
                    x_hat=f["x_hat"] if "x_hat" in f.files else None,
                )
        except HysfuzzError:
            raise
        except OSError as exc:
            if exc.errno is not None:
                raise os_error(exc, path, "read") from None
            raise ParameterError(f"cannot read {path}: {what} ({exc})") from None
        except (ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            reason = f"missing {exc}" if isinstance(exc, KeyError) else f"{type(exc).__name__}: {exc}"
            raise ParameterError(f"cannot read {path}: {what} ({reason})") from None

    def to_csv(self, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write t, y, y_ref, e, u, u_cmd, omega, the states, diagnostics and parameters as CSV (atomically)."""
        path = refuse_existing(path, force)
        cols = {"t": self.t, "y": self.y, "y_ref": self.y_ref, "e": self.e, "u": self.u, "u_cmd": self.u_cmd,
                "s": self.s, "omega": self.omega}
        for i in range(self.x.shape[1]):
            cols[f"x{i + 1}"] = self.x[:, i]
        if self.x_hat is not None:
            for i in range(self.x_hat.shape[1]):
                cols[f"x{i + 1}_hat"] = self.x_hat[:, i]
        cols.update(self.diagnostics)
        for nm, arr in self.params.items():
            for j in range(arr.shape[1]):
                cols[f"{nm}_{j}"] = arr[:, j]
        data = np.column_stack(list(cols.values()))
        return atomic_write(
            path, lambda fh: np.savetxt(fh, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g"),
            binary=False, force=force,
        )


def _truncate(res: SimulationResult, i: int) -> SimulationResult:
    cut = {k: getattr(res, k)[:i] for k in ("t", "x", "u", "u_cmd", "s", "omega", "r", "z")}
    return SimulationResult(**cut, diagnostics={k: v[:i] for k, v in res.diagnostics.items()},
                            blocks=res.blocks, scenario=res.scenario, controller=res.controller, mode=res.mode,
                            settings=res.settings, wall_s=res.wall_s,
                            x_hat=None if res.x_hat is None else res.x_hat[:i])


def check_grid(name: str, t: Any) -> np.ndarray:
    """Validate an output grid: finite, starting at 0 or later, strictly increasing."""
    a = finite_vector(name, t)
    if a.size < 2:
        raise ParameterError(f"{name} must have at least two points (got {a.tolist()})")
    if np.any(np.diff(a) <= 0):
        i = int(np.argmax(np.diff(a) <= 0)) + 1
        raise ParameterError(
            f"{name} must be strictly increasing (got {name}[{i - 1}]={a[i - 1]:g}, {name}[{i}]={a[i]:g})"
        )
    return a
