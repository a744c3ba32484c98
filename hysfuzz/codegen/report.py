"""The result of :func:`hysfuzz.codegen.verify`: the differences between the C code and CasADi, and their report."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["VerifyReport"]


@dataclass
class VerifyReport:
    """The comparison of the compiled C code with the CasADi Functions (:func:`verify`).

    Attributes
    ----------
    precision : str
        ``"double"`` or ``"float"`` (the C type the code was compiled with).
    n_points : int
        Random points compared.
    law_max_abs, step_u_max_abs, step_z_max_abs, step_m_max_abs : float
        Largest absolute difference of u (law), u (step), z_next (step) and m_next (step, the direction memory)
        over the points.
    max_rel : float
        Largest difference relative to ``max(1, |value|)`` over all outputs.
    closed_loop_max_abs : float or None
        Largest absolute difference of the closed-loop signals (x, u, hysteresis output w, z) between the
        sampled simulation and the same loop with the compiled step function (None without a scenario).
    closed_loop_max_rel : float or None
        The same difference relative to ``max(1, |value|)`` (what :attr:`ok` bounds: it stays meaningful when
        the closed loop diverges).
    closed_loop_T : float or None
        Horizon of the closed-loop comparison (s). If the sampled simulation fails before it (the loop diverges),
        the comparison covers the samples before the failure: ``details["closed_loop_status"] == "failed"``.
    invalid_input_ok : bool
        The compiled step function returned its error code, held u and left z unchanged on a NaN measurement.
    tolerance : float
        The bound ``max_rel`` (random points) must stay below for :attr:`ok`.
    closed_loop_tolerance : float
        The bound ``closed_loop_max_rel`` must stay below for :attr:`ok`. It is looser than ``tolerance``:
        the simulator evaluates the step inside one larger CasADi graph (step, plant and reference composed), whose
        rounding can differ from the standalone step in the last bit, and a closed loop amplifies such
        differences over thousands of samples (see ``docs/codegen.md``).
    """

    precision: str
    n_points: int
    law_max_abs: float
    step_u_max_abs: float
    step_z_max_abs: float
    step_m_max_abs: float
    max_rel: float
    closed_loop_max_abs: float | None
    closed_loop_max_rel: float | None
    closed_loop_T: float | None
    invalid_input_ok: bool
    tolerance: float
    closed_loop_tolerance: float = 1e-9
    compiler: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def max_abs(self) -> float:
        """Largest absolute difference at the random points (law and step, all outputs)."""
        return max(self.law_max_abs, self.step_u_max_abs, self.step_z_max_abs, self.step_m_max_abs)

    @property
    def ok(self) -> bool:
        """True when every difference is within :attr:`tolerance` and invalid input is handled."""
        cl = self.closed_loop_max_rel
        return bool(self.max_rel <= self.tolerance and (cl is None or cl <= self.closed_loop_tolerance)
                    and self.invalid_input_ok)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "precision": self.precision, "n_points": self.n_points, "law_max_abs": self.law_max_abs,
            "step_u_max_abs": self.step_u_max_abs, "step_z_max_abs": self.step_z_max_abs,
            "step_m_max_abs": self.step_m_max_abs,
            "max_abs": self.max_abs, "max_rel": self.max_rel, "closed_loop_max_abs": self.closed_loop_max_abs,
            "closed_loop_max_rel": self.closed_loop_max_rel, "closed_loop_T": self.closed_loop_T,
            "closed_loop_status": self.details.get("closed_loop_status"),
            "closed_loop_message": self.details.get("closed_loop_message"),
            "invalid_input_ok": self.invalid_input_ok, "tolerance": self.tolerance,
            "closed_loop_tolerance": self.closed_loop_tolerance, "ok": self.ok, "compiler": self.compiler,
        }

    def lines(self) -> list[str]:
        """Human-readable report lines (what ``hysfuzz codegen --verify`` prints)."""
        out = [
            f"compiled with {self.compiler} ({self.precision})",
            f"random points: {self.n_points}",
            f"max |C - CasADi| law u: {self.law_max_abs:.3e}",
            f"max |C - CasADi| step u: {self.step_u_max_abs:.3e}",
            f"max |C - CasADi| step z_next: {self.step_z_max_abs:.3e}",
            f"max |C - CasADi| step m_next: {self.step_m_max_abs:.3e}",
            f"max relative difference: {self.max_rel:.3e}",
        ]
        if self.closed_loop_max_abs is not None:
            d = self.details
            if d.get("closed_loop_status") == "failed":
                out.append(f"closed loop: the sampled simulation failed at t = {d['closed_loop_t_end']:g} s "
                           f"(before the horizon {self.closed_loop_T:g} s): {d['closed_loop_message']}")
                out.append(f"closed loop compared over the {d['closed_loop_samples']} samples before the failure, "
                           f"the compiled step in the loop diverges the same way")
            out.append(f"closed loop over {d.get('closed_loop_t_end', self.closed_loop_T):g} s, "
                       f"max |C - Python| of x, u, w, z: {self.closed_loop_max_abs:.3e} "
                       f"(relative {self.closed_loop_max_rel:.3e}; y {d.get('closed_loop_max_abs_y', 0.0):.3e}, "
                       f"u {d.get('closed_loop_max_abs_u', 0.0):.3e}, z {d.get('closed_loop_max_abs_z', 0.0):.3e}); "
                       f"samples with another direction s: {d.get('closed_loop_s_mismatch', 0)}")
        out.append(f"invalid measurement (NaN) held u, z and m: {'yes' if self.invalid_input_ok else 'NO'}")
        out.append(f"max difference: {max(self.max_abs, self.closed_loop_max_abs or 0.0):.3e}")
        cl = "" if self.closed_loop_max_rel is None else \
            f", closed loop {self.closed_loop_max_rel:.1e} relative (tolerance {self.closed_loop_tolerance:.1e})"
        out.append(f"{'OK' if self.ok else 'FAILED'}: random points {self.max_rel:.1e} relative "
                   f"(tolerance {self.tolerance:.1e}){cl}")
        return out

