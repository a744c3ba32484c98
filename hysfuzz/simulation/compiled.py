"""Compiled sampled-mode loops: CasADi C code generation of one sample, a C driver loop, gcc, ctypes.

The sampled closed loop is one CasADi Function ``io(X_k, t_k, p) -> (X_{k+1}, y_k)`` (the state update and
the recorded signals at t_k). This module generates its C code with :class:`casadi.CodeGenerator`, appends a
small driver that loops it over the grid (writing straight into numpy arrays, no copies) and, optionally,
accumulates run metrics without storing the trajectory, compiles the source with the system C compiler and
loads it with :mod:`ctypes` (whose calls release the GIL, so threads run loops in parallel).

Compiled libraries are cached on disk under ``$HYSFUZZ_CACHE_DIR`` (default ``~/.cache/hysfuzz``), named by a
hash of the generated source and the compiler flags, and written atomically, so a second process (or a Dask
worker on the same file system) loads the library instead of compiling it. The arithmetic is plain IEEE C
(``-O3 -fno-plt``, no ``-ffast-math``, no ``-march``, so no FMA contraction): the results are those of the CasADi
virtual machine to rounding.

When no C compiler is found (or compilation fails) :func:`compile_loop` returns None and the caller falls back
to the CasADi virtual machine.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["CompiledLoop", "compile_loop", "compiler", "cache_dir", "FLAGS", "N_ACC_FIXED"]

FLAGS = ("-O3", "-fPIC", "-shared", "-fno-fast-math", "-fno-plt")
#: the fixed accumulators before the per-output min/max: see ``_DRIVER``
N_ACC_FIXED = 7
_DRIVER_VERSION = "5"

# The driver. io: (X[nX], t, p[np]) -> (X_next[nX], y[ny]); y[0] = u, y[3] = y_m (layout of simulation.loop._Loop).
# acc: [sum e^2, sum e^2 for t >= t_after, count t >= t_after, max|e|, max|u|, max_j |X_j|, first non-finite k
#       (or -1)], then min(y_i), max(y_i) for each i: NaN if y_i was NaN at some sample; kept for the outputs
#       i >= HF_Y0 only (the diagnostics, which the sweeps' failure rules read) and only when the trajectory is
#       not stored (a stored trajectory carries its own); the others are NaN (not tracked).
_DRIVER = r"""
#include <stdlib.h>
#include <math.h>
#include <string.h>
#include <stdint.h>

#define HF_NX %(nX)d
#define HF_NY %(ny)d
#define HF_NACC %(nacc)d
#define HF_Y0 %(y0)d

static int hf_isfinite(double v) { return v == v && v - v == 0.0; }

/* store != 0: X_out has (N+1) x nX, Y_out (N+1) x ny, row-major; store == 0: only acc and X_out's last row. */
int hysfuzz_loop(const double* X0, const double* t, long N, const double* p, double* X_out, double* Y_out,
                 double* acc, double t_after, int store) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  %(fn)s_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = (const casadi_real**) malloc(sizeof(casadi_real*) * (sz_arg > 3 ? sz_arg : 3));
  casadi_real** res = (casadi_real**) malloc(sizeof(casadi_real*) * (sz_res > 2 ? sz_res : 2));
  casadi_int* iw = (casadi_int*) malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
  casadi_real* w = (casadi_real*) malloc(sizeof(casadi_real) * (sz_w > 0 ? sz_w : 1));
  double bufA[HF_NX], bufB[HF_NX], ybuf[HF_NY], scratch[HF_NX], ymin[HF_NY], ymax[HF_NY];
  int ynan[HF_NY];
  double *cur, *nxt;
  /* the accumulators live in locals (acc could alias the state buffers, which would force a load and a store
     per element) and are written to acc at the end; same comparisons in the same order as before */
  double se2 = 0, se2_after = 0, n_after = 0, emax = 0, umax = 0, xmax = 0, first_bad = -1;
  long k;
  int i;
  if (!arg || !res || !iw || !w) { free(arg); free(res); free(iw); free(w); return -1; }
  for (i = 0; i < HF_NY; ++i) { ymin[i] = INFINITY; ymax[i] = -INFINITY; ynan[i] = 0; }
  if (store) { memcpy(X_out, X0, sizeof(double) * HF_NX); cur = X_out; }
  else { memcpy(bufA, X0, sizeof(double) * HF_NX); cur = bufA; }
  for (k = 0; k <= N; ++k) {
    double *y = store ? Y_out + k * HF_NY : ybuf;
    if (k < N) nxt = store ? X_out + (k + 1) * HF_NX : (cur == bufA ? bufB : bufA);
    else nxt = scratch;
    arg[0] = cur; arg[1] = t + k; arg[2] = p;
    res[0] = nxt; res[1] = y;
    if (%(fn)s(arg, res, iw, w, 0)) { free(arg); free(res); free(iw); free(w); return 1; }
    {
      double e = y[3] - cur[0], e2 = e * e, ae = fabs(e), au = fabs(y[0]);
      se2 += e2;
      if (t[k] >= t_after - 1e-12) { se2_after += e2; n_after += 1; }
      if (ae > emax || ae != ae) emax = ae;
      if (au > umax || au != au) umax = au;
      {
        /* max |X_j| on the bit patterns: with the sign bit cleared, the IEEE order of magnitudes is the
           unsigned integer order, and every NaN is above inf, so the maximum propagates NaN; four independent
           maxima break the dependency chain of one */
        uint64_t m0 = 0, m1 = 0, m2 = 0, m3 = 0, b;
        const uint64_t mask = 0x7fffffffffffffffULL;
        double a;
        for (i = 0; i + 3 < HF_NX; i += 4) {
          memcpy(&b, cur + i, 8); b &= mask; m0 = b > m0 ? b : m0;
          memcpy(&b, cur + i + 1, 8); b &= mask; m1 = b > m1 ? b : m1;
          memcpy(&b, cur + i + 2, 8); b &= mask; m2 = b > m2 ? b : m2;
          memcpy(&b, cur + i + 3, 8); b &= mask; m3 = b > m3 ? b : m3;
        }
        for (; i < HF_NX; ++i) { memcpy(&b, cur + i, 8); b &= mask; m0 = b > m0 ? b : m0; }
        m0 = m1 > m0 ? m1 : m0; m2 = m3 > m2 ? m3 : m2; m0 = m2 > m0 ? m2 : m0;
        memcpy(&a, &m0, 8);
        if (a > xmax || a != a) xmax = a;
      }
      /* xmax propagates NaN and keeps inf, so it is non-finite from the first non-finite state on */
      if (first_bad < 0 && !hf_isfinite(xmax)) first_bad = (double) k;
      if (!store) {  /* stored trajectories carry their own min / max */
        /* branch-free (selects the compiler vectorises); a NaN is remembered apart and wins at the end, as it
           would if it were carried in the minimum (NaN < v and v < NaN are both false) */
        for (i = HF_Y0; i < HF_NY; ++i) {
          double v = y[i];
          ymin[i] = v < ymin[i] ? v : ymin[i];
          ymax[i] = v > ymax[i] ? v : ymax[i];
          ynan[i] |= v != v;
        }
      }
    }
    if (k < N) cur = nxt;
  }
  acc[0] = se2; acc[1] = se2_after; acc[2] = n_after; acc[3] = emax; acc[4] = umax; acc[5] = xmax;
  acc[6] = first_bad;
  for (i = 0; i < HF_NY; ++i) {
    int keep = !store && i >= HF_Y0;
    acc[7 + 2 * i] = !keep || ynan[i] ? NAN : ymin[i];
    acc[8 + 2 * i] = !keep || ynan[i] ? NAN : ymax[i];
  }
  if (!store) memcpy(X_out, cur, sizeof(double) * HF_NX);
  free(arg); free(res); free(iw); free(w);
  return 0;
}
"""

_lock = threading.Lock()


def compiler() -> str | None:
    """The C compiler used: ``$CC`` if set, else ``cc``, ``gcc`` or ``clang`` on the PATH; None if none."""
    cand = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for c in cand:
        path = shutil.which(c)
        if path:
            return path
    return None


def cache_dir() -> Path:
    """Where compiled loops are kept: ``$HYSFUZZ_CACHE_DIR`` or ``~/.cache/hysfuzz``."""
    return Path(os.environ.get("HYSFUZZ_CACHE_DIR") or Path.home() / ".cache" / "hysfuzz")


class CompiledLoop:
    """A loaded compiled loop of ``io`` (see the module docstring); thread-safe, GIL released while it runs."""

    def __init__(self, path: Path, nX: int, ny: int, n_p: int, track_from: int = 0) -> None:
        self.path, self.nX, self.ny, self.n_p, self.track_from = path, nX, ny, n_p, track_from
        self.n_acc = N_ACC_FIXED + 2 * ny
        lib = ctypes.CDLL(str(path))
        f = lib.hysfuzz_loop
        dp = ctypes.POINTER(ctypes.c_double)
        f.argtypes = [dp, dp, ctypes.c_long, dp, dp, dp, dp, ctypes.c_double, ctypes.c_int]
        f.restype = ctypes.c_int
        self._lib, self._f = lib, f

    @staticmethod
    def _ptr(a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def run(self, X0: np.ndarray, t: np.ndarray, p: np.ndarray | None = None, *, store: bool = True,
            t_after: float = 0.0) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Loop over the grid ``t`` (N + 1 points) from ``X0``.

        Returns ``(X, Y, acc)``: with ``store`` X is (N + 1, nX) and Y (N + 1, ny); without, X is the final
        state (nX,), Y None; ``acc`` the accumulators of the driver (module source).
        """
        X0 = np.ascontiguousarray(X0, dtype=float)
        if X0.size != self.nX:  # the C loop copies nX numbers from X0: never read past a shorter one
            raise ValueError(f"X0 must have {self.nX} numbers, the loop's state (got {X0.size})")
        t = np.ascontiguousarray(t, dtype=float)
        N = t.size - 1
        pv = np.ascontiguousarray(np.zeros(1) if p is None or np.size(p) == 0 else p, dtype=float)
        acc = np.empty(self.n_acc)
        if store:
            X = np.empty((N + 1, self.nX))
            Y = np.empty((N + 1, self.ny))
        else:
            X = np.empty(self.nX)
            Y = np.empty(1)
        rc = self._f(self._ptr(X0), self._ptr(t), N, self._ptr(pv), self._ptr(X), self._ptr(Y), self._ptr(acc),
                     float(t_after), int(store))
        if rc != 0:
            raise RuntimeError(f"compiled loop {self.path.name} returned {rc}")
        return X, (Y if store else None), acc


def _track_from(io: ca.Function, track_from: int) -> int:
    ny = io.size1_out(1)
    if isinstance(track_from, bool) or not isinstance(track_from, int) or not 0 <= track_from <= ny:
        raise ValueError(f"track_from must be an integer in [0, {ny}] (the outputs of io; got {track_from!r})")
    return track_from


def source(io: ca.Function, track_from: int = 0) -> str:
    """The C source of the compiled loop of ``io`` (CasADi-generated code of ``io`` plus the driver).

    ``track_from``: the first output whose minimum and maximum the loop keeps when it does not store the
    trajectory (see the driver's accumulators); the sampled mode passes its first diagnostic.
    """
    y0 = _track_from(io, track_from)
    nX, ny = io.size1_out(0), io.size1_out(1)
    cg = ca.CodeGenerator(f"{io.name()}.c", {"with_header": False, "casadi_real": "double",
                                            "casadi_int": "long long int"})
    cg.add(io)
    return cg.dump() + _DRIVER % {"nX": nX, "ny": ny, "nacc": N_ACC_FIXED + 2 * ny, "y0": y0, "fn": io.name()}


_LOADED: dict[str, CompiledLoop] = {}


def library_path(kind: str, src: str, flags: Sequence[str], version: str) -> tuple[str, Path]:
    """``(key, path)`` of the shared library compiled from ``src`` with ``flags`` in the disk cache: the key is a
    SHA-256 of the driver ``version``, the flags, the CasADi version and the source; the file
    ``<kind>_<key[:24]>.so`` of :func:`cache_dir`."""
    key = hashlib.sha256("\0".join([version, " ".join(flags), ca.__version__, src]).encode()).hexdigest()
    return key, cache_dir() / f"{kind}_{key[:24]}.so"


def ensure_library(so: Path, src: str, cc: str, flags: Sequence[str], libs: Sequence[str]) -> None:
    """Compile ``src`` into ``so`` unless it is there: in a temporary folder of the cache, then moved in place
    (atomic: concurrent compilers of the same source are harmless). Raises OSError or SubprocessError."""
    if so.exists():
        return
    so.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=so.parent) as tmp:
        c_file = Path(tmp) / "lib.c"
        c_file.write_text(src)
        out = Path(tmp) / "lib.so"
        subprocess.run([cc, *flags, str(c_file), "-o", str(out), *libs], check=True, capture_output=True,
                       timeout=300)
        os.replace(out, so)


def compile_loop(io: ca.Function, track_from: int = 0) -> CompiledLoop | None:
    """Compile (or load from the disk cache) the loop of ``io``; None when no compiler is available or it fails.

    ``track_from``: see :func:`source`.
    """
    cc = compiler()
    if cc is None:
        return None
    src = source(io, track_from)
    key, so = library_path("loop", src, FLAGS, _DRIVER_VERSION)
    with _lock:
        if key in _LOADED:
            return _LOADED[key]
        try:
            ensure_library(so, src, cc, FLAGS, ["-lm"])
            loop = CompiledLoop(so, io.size1_out(0), io.size1_out(1), io.size1_in(2), track_from)
        except (OSError, subprocess.SubprocessError):
            return None
        _LOADED[key] = loop
        return loop
