"""The compiled wrapper of an exported controller, loaded with :mod:`ctypes`."""

from __future__ import annotations

import ctypes
import os
from typing import Any

import numpy as np

__all__ = ["CompiledController"]


class CompiledController:
    """The compiled wrapper loaded with ctypes.

    ``init()``, ``step(x, r)``, ``law(x, r, s)``, and the state: ``z`` (controller state), ``m`` (direction
    memory ``[v_ext, s_prev]``), ``u_prev`` (the held command), ``state.n_steps``, ``state.n_rejected``.
    """

    def __init__(self, library: str | os.PathLike, name: str, n: int, nz: int, precision: str = "double") -> None:
        self.n, self.nz, self.name = n, nz, name
        real = ctypes.c_double if precision == "double" else ctypes.c_float
        self._real = real
        self.dtype = np.float64 if precision == "double" else np.float32

        class State(ctypes.Structure):
            _fields_ = [("z", real * nz), ("m", real * 2), ("u_prev", real), ("n_steps", ctypes.c_ulong),
                        ("n_rejected", ctypes.c_ulong)]

        self._lib = ctypes.CDLL(str(library))
        self.state = State()
        P = ctypes.POINTER(real)
        self._init = getattr(self._lib, f"{name}_init")
        self._init.argtypes, self._init.restype = [ctypes.POINTER(State)], None
        self._step = getattr(self._lib, f"{name}_step")
        self._step.argtypes, self._step.restype = [ctypes.POINTER(State), P, P, P], ctypes.c_int
        self._law = getattr(self._lib, f"{name}_law")
        self._law.argtypes, self._law.restype = [ctypes.POINTER(State), P, P, real, P], ctypes.c_int
        self._work = getattr(self._lib, f"{name}_work_bytes")
        self._work.argtypes, self._work.restype = [], ctypes.c_ulong
        self._u = real()
        self.init()

    def _arr(self, v: Any, size: int) -> Any:
        a = np.asarray(v, dtype=float).ravel()
        return (self._real * size)(*a[:size])

    def init(self) -> None:
        """``<name>_init``: initial parameters and input."""
        self._init(ctypes.byref(self.state))

    @property
    def z(self) -> np.ndarray:
        return np.array(self.state.z[:], dtype=float)

    @z.setter
    def z(self, value: Any) -> None:
        self.state.z[:] = [float(v) for v in np.asarray(value, dtype=float).ravel()]

    @property
    def m(self) -> np.ndarray:
        """The direction memory ``[v_ext, s_prev]``."""
        return np.array(self.state.m[:], dtype=float)

    @m.setter
    def m(self, value: Any) -> None:
        self.state.m[:] = [float(v) for v in np.asarray(value, dtype=float).ravel()]

    @property
    def u_prev(self) -> float:
        return float(self.state.u_prev)

    @u_prev.setter
    def u_prev(self, value: float) -> None:
        self.state.u_prev = float(value)

    @property
    def work_bytes(self) -> int:
        return int(self._work())

    def step(self, x: Any, r: Any) -> tuple[int, float]:
        """``<name>_step``: (return code, u); the state advances on success."""
        rc = self._step(ctypes.byref(self.state), self._arr(x, self.n), self._arr(r, self.n + 1),
                        ctypes.byref(self._u))
        return int(rc), float(self._u.value)

    def law(self, x: Any, r: Any, s: float) -> tuple[int, float]:
        """``<name>_law``: (return code, u) for a given s."""
        self._u.value = float("nan")
        rc = self._law(ctypes.byref(self.state), self._arr(x, self.n), self._arr(r, self.n + 1), float(s),
                       ctypes.byref(self._u))
        return int(rc), float(self._u.value)

