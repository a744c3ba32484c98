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
        Controller signals (IAFC: ``f_hat``, ``g_hat``, ``ePb``, ``u_iafc``).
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
                            settings=res.settings, wall_s=res.wall_s)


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
