"""The compiled wrapper of an exported controller, loaded with :mod:`ctypes` (the tests' and verify's view of C)."""

from __future__ import annotations

import ctypes
import os
from typing import Any

import numpy as np

__all__ = ["CompiledController", "instance_struct"]


def instance_struct(manifest: dict[str, Any], precision: str | None = None) -> tuple[type, type]:
    """ctypes types ``(<name>_t, <name>_params_t)`` of an export, rebuilt from its manifest (the header's layout).

    ``ctypes.sizeof`` of the first is the instance's size on this machine's ABI (what ``<name>_sizeof()`` says).
    """
    precision = precision or manifest.get("precision", "double")
    real = ctypes.c_double if precision == "double" else ctypes.c_float
    nz = int(manifest["n_states"])
    fields = [(f["name"], int(f["size"]), bool(f["vector"])) for f in manifest["runtime_parameters"]]
    wr, npar = manifest["sizes"]["wrapper"], int(manifest["sizes"]["n_params"])

    class Params(ctypes.Structure):
        _fields_ = [(nm, real * size if vec else real) for nm, size, vec in fields]

    class State(ctypes.Structure):
        _fields_ = [("z", real * nz), ("m", real * 2), ("u_prev", real), ("n_steps", ctypes.c_uint64),
                    ("n_rejected", ctypes.c_uint64), ("n_off_rate", ctypes.c_uint64), ("status", ctypes.c_uint),
                    ("params", Params), ("p", real * npar),
                    ("arg", ctypes.c_void_p * wr["sz_arg"]), ("res", ctypes.c_void_p * wr["sz_res"]),
                    ("iw", ctypes.c_int * wr["sz_iw"]), ("w", real * wr["sz_w"]), ("z_next", real * nz),
                    ("m_next", real * 2)]

    return State, Params


class CompiledController:
    """One ``<name>_t`` instance of the compiled wrapper, loaded with ctypes.

    ``init()``, ``set_params(values)``, ``step(x, r, dt=0)``, ``law(x, r, s)``, and the instance's fields: ``z``
    (controller state), ``m`` (direction memory ``[p, s_prev]``), ``u_prev`` (the held command),
    ``state.n_steps``, ``state.n_rejected``, ``state.status``... The layout of ``<name>_t`` is rebuilt from the
    manifest and checked against the library's ``<name>_sizeof()``.
    """

    def __init__(self, library: str | os.PathLike, name: str, manifest: dict[str, Any],
                 precision: str | None = None) -> None:
        self.name, self.manifest = name, manifest
        self.n, self.nz = int(manifest["n"]), int(manifest["n_states"])
        precision = precision or manifest.get("precision", "double")
        real = ctypes.c_double if precision == "double" else ctypes.c_float
        self._real = real
        self.dtype = np.float64 if precision == "double" else np.float32
        self.fields = [(f["name"], int(f["size"]), bool(f["vector"])) for f in manifest["runtime_parameters"]]
        State, Params = instance_struct(manifest, precision)
        self.Params = Params
        self._lib = ctypes.CDLL(str(library))
        size = getattr(self._lib, f"{name}_sizeof")
        size.restype = ctypes.c_ulong
        if int(size()) != ctypes.sizeof(State):
            raise RuntimeError(f"{name}_t has {int(size())} bytes in {library} but {ctypes.sizeof(State)} in its "
                               f"manifest's layout ({precision}): not the library of this export")
        self.state = State()
        P = ctypes.POINTER(real)
        S = ctypes.POINTER(State)
        self._init = getattr(self._lib, f"{name}_init")
        self._init.argtypes, self._init.restype = [S], None
        self._set = getattr(self._lib, f"{name}_set_params")
        self._set.argtypes, self._set.restype = [S, ctypes.POINTER(Params)], ctypes.c_int
        self._step = getattr(self._lib, f"{name}_step")
        self._step.argtypes, self._step.restype = [S, P, P, real, P], ctypes.c_int
        self._law = getattr(self._lib, f"{name}_law")
        self._law.argtypes, self._law.restype = [S, P, P, real, P], ctypes.c_int
        self._work = getattr(self._lib, f"{name}_work_bytes")
        self._work.argtypes, self._work.restype = [], ctypes.c_ulong
        self._u = real()
        self.init()

    def _arr(self, v: Any, size: int) -> Any:
        a = np.asarray(v, dtype=float).ravel()
        return (self._real * size)(*a[:size])

    def init(self) -> None:
        """``<name>_init``: the design's parameters, z(0), m(0), u0."""
        self._init(ctypes.byref(self.state))

    def params(self) -> dict[str, np.ndarray]:
        """The parameters in use (``c->params``), by field."""
        ps = self.state.params
        return {nm: np.array(getattr(ps, nm)[:] if vec else [getattr(ps, nm)], dtype=float)
                for nm, _, vec in self.fields}

    def set_params(self, values: dict[str, Any]) -> int:
        """``<name>_set_params`` with the given fields (the others from the parameters in use); its return code."""
        cur = self.params()
        cur.update({k: np.asarray(v, dtype=float).reshape(-1) for k, v in values.items()})
        p = self.Params()
        for nm, size, vec in self.fields:
            if vec:
                getattr(p, nm)[:] = [float(x) for x in cur[nm][:size]]
            else:
                setattr(p, nm, float(cur[nm][0]))
        return int(self._set(ctypes.byref(self.state), ctypes.byref(p)))

    @property
    def z(self) -> np.ndarray:
        return np.array(self.state.z[:], dtype=float)

    @z.setter
    def z(self, value: Any) -> None:
        self.state.z[:] = [float(v) for v in np.asarray(value, dtype=float).ravel()]

    @property
    def m(self) -> np.ndarray:
        """The direction memory ``[p, s_prev]`` (:meth:`hysfuzz.Controller.direction`)."""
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

    @property
    def instance_bytes(self) -> int:
        return ctypes.sizeof(self.state)

    def step(self, x: Any, r: Any, dt: float = 0.0) -> tuple[int, float]:
        """``<name>_step``: (return code, u); the state advances on success. ``dt = 0``: params.Ts."""
        rc = self._step(ctypes.byref(self.state), self._arr(x, self.n), self._arr(r, self.n + 1), float(dt),
                        ctypes.byref(self._u))
        return int(rc), float(self._u.value)

    def law(self, x: Any, r: Any, s: float) -> tuple[int, float]:
        """``<name>_law``: (return code, u) for a given s."""
        self._u.value = float("nan")
        rc = self._law(ctypes.byref(self.state), self._arr(x, self.n), self._arr(r, self.n + 1), float(s),
                       ctypes.byref(self._u))
        return int(rc), float(self._u.value)
