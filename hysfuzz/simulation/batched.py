"""Batched sampled-mode loops: B runs of one closed loop in one compiled loop, the runs as the innermost dimension.

A sweep's runs of one scenario share everything but their parameters and initial states. This module takes the
CasADi C code of one sample ``io(X_k, t_k, p) -> (X_{k+1}, y_k)`` (the Function that
:mod:`hysfuzz.simulation.compiled` loops for one run), rewrites its straight-line body so that every input and
output is read from or written to a structure of arrays (element ``j`` of lane ``l`` at ``[j * B + l]``) and puts
it inside ``#pragma omp simd`` over the B lanes. gcc then runs the arithmetic on vector registers and calls the
vector variants of ``exp`` and ``sin`` from glibc's libmvec (``_ZGVdN4v_exp`` with AVX2, ``_ZGVbN2v_exp``
without), declared with ``#pragma omp declare simd`` since glibc's header only declares them under
``-ffast-math``. The flags are ``-O3 -fopenmp-simd -fno-math-errno -ffp-contract=off`` (no fast-math, no FMA
contraction: every operation is the IEEE one of the scalar loop, except that libmvec's ``exp``/``sin`` may
differ from libm's in the last bits, within their 4 ulp bound), plus ``-mavx2`` when the CPU has it (part of the
cache key, so a library is only loaded on a machine of its kind).

The driver keeps per-lane accumulators (the metrics of :mod:`hysfuzz.simulation.compiled`'s driver, same
definitions) and the first non-finite sample of each lane, so one lane's failure never touches another: a lane
whose state stops being finite keeps computing NaN on its own lane and reports the sample where it started.

:func:`compile_batched` returns None when no compiler is found, compilation fails, or the generated body holds
an operation the rewriter does not know; callers then use the scalar loop.
"""

from __future__ import annotations

import ctypes
import re
import subprocess
import threading
from pathlib import Path

import casadi as ca
import numpy as np

from ._setting import Setting, _Restore
from .compiled import N_ACC_FIXED, _track_from, compiler, ensure_library, library_path

__all__ = ["BatchedLoop", "compile_batched", "batched_source", "LANES", "flags", "use_batched_loop",
           "batched_loop_setting"]

#: runs per batch (two AVX2 vectors of 4 doubles)
LANES = 8
_VERSION = "2"
_BASE_FLAGS = ("-O3", "-fPIC", "-shared", "-fno-plt", "-fopenmp-simd", "-fno-math-errno", "-fno-trapping-math",
               "-ffp-contract=off")
#: libm functions with a libmvec variant that the rewritten body may call
_VECTOR_MATH = ("exp", "sin", "cos", "log", "tanh", "pow", "atan", "sqrt")
_lock = threading.Lock()
#: None: batch sweep runs whenever the batched loop compiles; False: never (the scalar loop, one run at a time)
_BATCHED = Setting()


def use_batched_loop(flag: bool | None) -> _Restore:
    """Choose whether :func:`hysfuzz.sweep` runs its compiled runs B at a time (None, True) or one by one (False).

    The setting is read when a sweep starts (its worker processes follow it). Used in a ``with`` statement, the
    previous setting is restored at its end.
    """
    return _BATCHED.set(flag)


def batched_loop_setting() -> bool | None:
    """The current setting of :func:`use_batched_loop`."""
    return _BATCHED.value


def _cpu_has(flag: str) -> bool:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return flag in line.split()
    except OSError:
        pass
    return False


def flags() -> tuple[str, ...]:
    """The compiler flags of the batched loop on this machine: the widest of AVX-512F, AVX2 the CPU has.

    (libmvec's ``_ZGVeN8v_*`` with AVX-512, ``_ZGVdN4v_*`` with AVX2, ``_ZGVbN2v_*`` otherwise.) No ``-mfma``
    and ``-ffp-contract=off``: no fused multiply-adds, so the arithmetic is the scalar loop's.
    """
    if _cpu_has("avx512f"):
        return _BASE_FLAGS + ("-mavx2", "-mavx512f")
    return _BASE_FLAGS + (("-mavx2",) if _cpu_has("avx2") else ())


_HEADER = r"""
#include <math.h>
#include <string.h>
#include <stdlib.h>
#define HF_B %(B)d
#define HF_NX %(nX)d
#define HF_NY %(ny)d
#define HF_NP %(np)d
#define HF_Y0 %(y0)d
%(decls)s
static inline double hf_fmax(double x, double y) { return x > y ? x : (y != y ? x : y); }  /* C99 fmax */
static inline double hf_fmin(double x, double y) { return x < y ? x : (y != y ? x : y); }  /* C99 fmin */
static inline double hf_sign(double x) { return x < 0 ? -1 : x > 0 ? 1 : x; }

static void hf_io_batch(const double* restrict X, double t, const double* restrict P, double* restrict Xn,
                        double* restrict Y) {
  long l;
  #pragma omp simd
  for (l = 0; l < HF_B; ++l) {
%(body)s
  }
}

/* X0: nX x B (structure of arrays), P: np x B, X_out: nX x B (final states), acc: B x nacc.
   acc per lane: [sum e^2, sum e^2 for t >= t_after, count t >= t_after, max|e|, max|u|, max_j |X_j|,
   first non-finite k (or -1), then min(y_i), max(y_i) for each i >= HF_Y0, NaN for the others]: the scalar
   driver's definitions. */
int hysfuzz_batch(const double* X0, const double* t, long N, const double* P, double* X_out, double* acc,
                  double t_after) {
  double *cur = (double*) malloc(sizeof(double) * HF_NX * HF_B);
  double *nxt = (double*) malloc(sizeof(double) * HF_NX * HF_B);
  double *y = (double*) malloc(sizeof(double) * HF_NY * HF_B);
  double se2[HF_B], se2a[HF_B], na[HF_B], emax[HF_B], umax[HF_B], xmax[HF_B], fb[HF_B];
  double ymin[HF_NY][HF_B], ymax[HF_NY][HF_B];
  int ynan[HF_NY][HF_B];
  long k;
  int i, l;
  if (!cur || !nxt || !y) { free(cur); free(nxt); free(y); return -1; }
  memcpy(cur, X0, sizeof(double) * HF_NX * HF_B);
  for (l = 0; l < HF_B; ++l) { se2[l] = 0; se2a[l] = 0; na[l] = 0; emax[l] = 0; umax[l] = 0; xmax[l] = 0; fb[l] = -1; }
  for (i = 0; i < HF_NY; ++i)
    for (l = 0; l < HF_B; ++l) { ymin[i][l] = INFINITY; ymax[i][l] = -INFINITY; ynan[i][l] = 0; }
  for (k = 0; k <= N; ++k) {
    const int after = t[k] >= t_after - 1e-12;
    hf_io_batch(cur, t[k], P, nxt, y);
    #pragma omp simd
    for (l = 0; l < HF_B; ++l) {
      double e = y[3 * HF_B + l] - cur[l], e2 = e * e, ae = fabs(e), au = fabs(y[l]);
      se2[l] += e2;
      if (after) { se2a[l] += e2; na[l] += 1; }
      if (ae > emax[l] || ae != ae) emax[l] = ae;
      if (au > umax[l] || au != au) umax[l] = au;
    }
    for (i = 0; i < HF_NX; ++i) {
      #pragma omp simd
      for (l = 0; l < HF_B; ++l) {
        double a = fabs(cur[i * HF_B + l]);
        if (a > xmax[l] || a != a) xmax[l] = a;
      }
    }
    for (l = 0; l < HF_B; ++l)  /* xmax propagates NaN and keeps inf: non-finite from the first bad state on */
      if (fb[l] < 0 && !(xmax[l] - xmax[l] == 0.0)) fb[l] = (double) k;
    for (i = HF_Y0; i < HF_NY; ++i) {  /* a NaN remembered apart wins at the end, as in the scalar driver */
      #pragma omp simd
      for (l = 0; l < HF_B; ++l) {
        double v = y[i * HF_B + l];
        ymin[i][l] = v < ymin[i][l] ? v : ymin[i][l];
        ymax[i][l] = v > ymax[i][l] ? v : ymax[i][l];
        ynan[i][l] |= v != v;
      }
    }
    if (k < N) { double* tmp = cur; cur = nxt; nxt = tmp; }
  }
  for (l = 0; l < HF_B; ++l) {
    double* a = acc + l * (%(nacc)d);
    a[0] = se2[l]; a[1] = se2a[l]; a[2] = na[l]; a[3] = emax[l]; a[4] = umax[l]; a[5] = xmax[l]; a[6] = fb[l];
    for (i = 0; i < HF_NY; ++i) {
      a[7 + 2 * i] = i < HF_Y0 || ynan[i][l] ? NAN : ymin[i][l];
      a[8 + 2 * i] = i < HF_Y0 || ynan[i][l] ? NAN : ymax[i][l];
    }
  }
  memcpy(X_out, cur, sizeof(double) * HF_NX * HF_B);
  free(cur); free(nxt); free(y);
  return 0;
}
"""


def _body(io: ca.Function) -> str | None:
    """The straight-line body of ``io``'s generated C, rewritten for lane ``l`` of the structure of arrays."""
    cg = ca.CodeGenerator("io.c", {"with_header": False, "casadi_real": "double", "casadi_int": "long long int"})
    cg.add(io)
    src = cg.dump()
    m = re.search(r"static int casadi_f0\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                  r"casadi_real\* w, int mem\) \{\n(.*?)\n  return 0;\n\}", src, re.S)
    if m is None:
        return None
    body = m.group(1).replace("casadi_real ", "double ")
    body = re.sub(r"arg\[0\]\? arg\[0\]\[(\d+)\] : 0", r"X[\1 * HF_B + l]", body)
    body = re.sub(r"arg\[1\]\? arg\[1\]\[0\] : 0", "t", body)
    body = re.sub(r"arg\[2\]\? arg\[2\]\[(\d+)\] : 0", r"P[\1 * HF_B + l]", body)
    body = re.sub(r"if \(res\[0\]!=0\) res\[0\]\[(\d+)\]=", r"Xn[\1 * HF_B + l]=", body)
    body = re.sub(r"if \(res\[1\]!=0\) res\[1\]\[(\d+)\]=", r"Y[\1 * HF_B + l]=", body)
    body = body.replace("casadi_fmax(", "hf_fmax(").replace("casadi_fmin(", "hf_fmin(")
    body = body.replace("casadi_fabs(", "fabs(").replace("casadi_sign(", "hf_sign(")
    # short-circuit || and && are branches, which stop the vectoriser; on 0/1 doubles without side effects
    # the non-short-circuit forms give the same value
    body = re.sub(r"\((a\d+)\|\|(a\d+)\)", r"((\1!=0 ? 1.0 : 0.0) + (\2!=0 ? 1.0 : 0.0) > 0.5 ? 1.0 : 0.0)", body)
    body = re.sub(r"\((a\d+)&&(a\d+)\)", r"((\1!=0 ? 1.0 : 0.0) + (\2!=0 ? 1.0 : 0.0) > 1.5 ? 1.0 : 0.0)", body)
    body = re.sub(r"\(!(a\d+)\)", r"(\1==0 ? 1.0 : 0.0)", body)
    # comparisons and selects as double-valued selects throughout: gcc vectorises them as blends on 64-bit
    # masks, where the int-valued C forms mix boolean widths that its vectoriser rejects
    body = re.sub(r"\((a\d+)(<=|<|==|!=)(a\d+)\)", r"(\1\2\3 ? 1.0 : 0.0)", body)
    body = re.sub(r"\((a\d+)\?(a\d+):0\)", r"(\1!=0 ? \2 : 0.0)", body)
    if re.search(r"\barg\b|\bres\b|\biw\b|\bw\[|casadi_", body):
        return None  # something the rewrite does not cover (a sparse input, a helper): use the scalar loop
    calls = set(re.findall(r"\b([A-Za-z_]\w*)\(", body)) - {"hf_fmax", "hf_fmin", "hf_sign", "fabs"}
    if not calls <= set(_VECTOR_MATH):
        return None
    return "\n".join("    " + ln for ln in body.splitlines())


def batched_source(io: ca.Function, B: int = LANES, track_from: int = 0) -> str | None:
    """The C source of the batched loop of ``io`` over ``B`` lanes, or None if its body cannot be rewritten.

    ``track_from``: the first output whose minimum and maximum are kept (as in
    :func:`hysfuzz.simulation.compiled.source`).
    """
    y0 = _track_from(io, track_from)
    body = _body(io)
    if body is None:
        return None
    calls = sorted(set(re.findall(r"\b([A-Za-z_]\w*)\(", body)) & set(_VECTOR_MATH))
    decls = "\n".join(f"#pragma omp declare simd notinbranch\nextern double {f}(double);" for f in calls
                      if f != "pow")
    if "pow" in calls:
        decls += "\n#pragma omp declare simd notinbranch\nextern double pow(double, double);"
    nX, ny, n_p = io.size1_out(0), io.size1_out(1), io.size1_in(2)
    return _HEADER % {"B": B, "nX": nX, "ny": ny, "np": max(n_p, 1), "nacc": N_ACC_FIXED + 2 * ny, "y0": y0,
                      "decls": decls, "body": body}


class BatchedLoop:
    """A loaded batched loop (see the module docstring); thread-safe, GIL released while it runs."""

    def __init__(self, path: Path, nX: int, ny: int, n_p: int, B: int, track_from: int = 0) -> None:
        self.path, self.nX, self.ny, self.n_p, self.B, self.track_from = path, nX, ny, n_p, B, track_from
        self.n_acc = N_ACC_FIXED + 2 * ny
        lib = ctypes.CDLL(str(path))
        f = lib.hysfuzz_batch
        dp = ctypes.POINTER(ctypes.c_double)
        f.argtypes = [dp, dp, ctypes.c_long, dp, dp, dp, ctypes.c_double]
        f.restype = ctypes.c_int
        self._lib, self._f = lib, f

    @staticmethod
    def _ptr(a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def run(self, X0: np.ndarray, t: np.ndarray, P: np.ndarray | None = None,
            t_after: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Run up to B runs over the grid ``t`` (N + 1 points).

        Parameters
        ----------
        X0 : (n, nX) array
            Initial states of the n <= B runs (a lane per run; unused lanes repeat the last run).
        t : (N + 1,) array
            The sample times (s).
        P : (n, n_p) array, optional
            The loop's parameters per run.
        t_after : float
            Start (s) of the second squared-error sum.

        Returns
        -------
        (final states (n, nX), accumulators (n, n_acc)) with the scalar driver's accumulator layout.
        """
        X0 = np.atleast_2d(np.asarray(X0, dtype=float))
        n = X0.shape[0]
        if not 1 <= n <= self.B:
            raise ValueError(f"a batch holds 1 to {self.B} runs (got {n})")
        lanes = np.r_[np.arange(n), np.full(self.B - n, n - 1)]
        Xs = np.ascontiguousarray(X0[lanes].T)
        if P is None or self.n_p == 0:
            Ps = np.zeros((1, self.B))
        else:
            Ps = np.ascontiguousarray(np.atleast_2d(np.asarray(P, dtype=float))[lanes].T)
        t = np.ascontiguousarray(t, dtype=float)
        Xf = np.empty((self.nX, self.B))
        acc = np.empty((self.B, self.n_acc))
        rc = self._f(self._ptr(Xs), self._ptr(t), t.size - 1, self._ptr(Ps), self._ptr(Xf), self._ptr(acc),
                     float(t_after))
        if rc != 0:
            raise RuntimeError(f"batched loop {self.path.name} returned {rc}")
        return Xf.T[:n].copy(), acc[:n]


_LOADED: dict[str, BatchedLoop] = {}


def compile_batched(io: ca.Function, B: int = LANES, track_from: int = 0) -> BatchedLoop | None:
    """Compile (or load from the disk cache) the batched loop of ``io``; None when it cannot.

    ``track_from``: the first output whose minimum and maximum are kept (see :func:`batched_source`).
    """
    cc = compiler()
    if cc is None:
        return None
    src = batched_source(io, B, track_from)
    if src is None:
        return None
    fl = flags()
    key, so = library_path("batch", src, fl, _VERSION)
    with _lock:
        if key in _LOADED:
            return _LOADED[key]
        try:
            ensure_library(so, src, cc, fl, ["-lmvec", "-lm"])
            loop = BatchedLoop(so, io.size1_out(0), io.size1_out(1), io.size1_in(2), B, track_from)
        except (OSError, subprocess.SubprocessError):
            return None
        _LOADED[key] = loop
        return loop
