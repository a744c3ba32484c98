"""The result of :func:`hysfuzz.codegen.verify`: the differences between the C code and CasADi, and their report."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .._text import num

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
    saturated_mse_tolerance : float
        In double, the bound on the relative difference of the tracking MSE of a closed loop whose input sits on
        an actuator limit (``details["closed_loop_clamped"] > 0``; such a loop is judged by its lockstep comparison
        and its MSE, see ``hysfuzz.codegen.verifier._judged`` and ``docs/codegen.md``).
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
    saturated_mse_tolerance: float = 1e-3
    compiler: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    signals: dict[str, float] = field(default_factory=dict)
    closed_loop_signals: dict[str, float] = field(default_factory=dict)

    @property
    def max_abs(self) -> float:
        """Largest absolute difference at the random points (law and step, all outputs)."""
        return max(self.law_max_abs, self.step_u_max_abs, self.step_z_max_abs, self.step_m_max_abs)

    @property
    def failed_signals(self) -> list[str]:
        """The compared signals whose relative difference is above its tolerance (or not a number)."""
        bad = [k for k, v in self.signals.items() if not v <= self.tolerance]
        bad += [f"closed loop {k}" for k, v in self.closed_loop_signals.items() if not v <= self.closed_loop_tolerance]
        if not self.signals and not self.max_rel <= self.tolerance:
            bad.append("random points")
        if self.closed_loop_max_rel is not None and not self.closed_loop_signals \
                and not self.closed_loop_max_rel <= self.closed_loop_tolerance:
            bad.append("closed loop")
        clamped = bool(self.details.get("closed_loop_clamped", 0))
        if self.precision == "double" and self.details.get("closed_loop_s_mismatch", 0) and not clamped:
            bad.append("closed loop direction s")  # a clamped loop: s is judged in lockstep (m_next)
        if self.precision == "double" and clamped and self.closed_loop_signals \
                and not self.details.get("closed_loop_mse_rel", 0.0) <= self.saturated_mse_tolerance:
            bad.append("closed loop tracking MSE")
        if not self.invalid_input_ok:
            bad.append("invalid-input handling")
        p = self.details.get("pil")
        if p is not None and clamped:  # a loop on its bound: the target's tracking MSE (see _judged)
            if not (p["samples"] == p["host_samples"] and p.get("mse_rel", float("inf"))
                    <= max(self.closed_loop_tolerance, self.saturated_mse_tolerance)):
                bad.append("target tracking MSE")
        elif p is not None and not (p["samples"] == p["host_samples"]
                                    and p["max_rel_y"] <= self.closed_loop_tolerance):
            bad.append("target y")
        if p is not None and not p.get("max_rel_u", float("inf")) <= p.get("u_tolerance", 0.0):
            bad.append("target u")  # the controller's output, sample by sample (hysfuzz.codegen.pil.U_ULPS)
        return bad

    @property
    def equal(self) -> bool:
        """"C equals Python": every compared signal within its tolerance and invalid input handled."""
        return not self.failed_signals

    @property
    def ran_to_end(self) -> bool | None:
        """"The closed loop ran to the end": the sampled simulation reached the horizon (None without one)."""
        if self.closed_loop_max_abs is None:
            return None
        return self.details.get("closed_loop_status") == "ok"

    @property
    def ok(self) -> bool:
        """True when C equals Python (:attr:`equal`) and the closed loop, if run, ran to the end."""
        return bool(self.equal and self.ran_to_end is not False)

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
            "equal": self.equal, "ran_to_end": self.ran_to_end, "failed_signals": self.failed_signals,
            "signals": dict(self.signals), "closed_loop_signals": dict(self.closed_loop_signals),
        }

    def lines(self) -> list[str]:
        """Human-readable report lines (what ``hysfuzz codegen --verify`` prints; numbers by :mod:`hysfuzz._text`)."""
        out = [
            f"compiled with {self.compiler} ({self.precision})",
            f"random points: {self.n_points}",
            f"max |C - CasADi| law u: {num(self.law_max_abs, '.3e')}",
            f"max |C - CasADi| step u: {num(self.step_u_max_abs, '.3e')}",
            f"max |C - CasADi| step z_next: {num(self.step_z_max_abs, '.3e')}",
            f"max |C - CasADi| step m_next: {num(self.step_m_max_abs, '.3e')}",
            f"max relative difference: {num(self.max_rel, '.3e')}",
        ]
        d = self.details
        if self.closed_loop_max_abs is not None:
            if d.get("closed_loop_status") == "failed":
                out.append(f"closed loop: the sampled simulation failed at t = {num(d['closed_loop_t_end'], 'g')} s "
                           f"(before the horizon {num(self.closed_loop_T, 'g')} s): {d['closed_loop_message']}")
                out.append(f"closed loop compared over the {d['closed_loop_samples']} samples before the failure, "
                           f"the compiled step in the loop diverges the same way")
            out.append(f"closed loop over {num(d.get('closed_loop_t_end', self.closed_loop_T), 'g')} s, "
                       f"max |C - Python| of x, u, w, z: {num(self.closed_loop_max_abs, '.3e')} "
                       f"(relative {num(self.closed_loop_max_rel, '.3e')}; "
                       f"y {num(d.get('closed_loop_max_abs_y', 0.0), '.3e')}, "
                       f"u {num(d.get('closed_loop_max_abs_u', 0.0), '.3e')}, "
                       f"z {num(d.get('closed_loop_max_abs_z', 0.0), '.3e')}); "
                       f"samples with another direction s: {d.get('closed_loop_s_mismatch', 0)}")
        if "closed_loop_clamped" in d:
            lk = d.get("closed_loop_lockstep") or {}
            out.append(f"closed loop max |u|: C {num(d['closed_loop_max_u_c'], '.6g')}, Python "
                       f"{num(d['closed_loop_max_u_python'], '.6g')}; samples on an actuator limit: "
                       f"{d['closed_loop_clamped']}"
                       + ("" if not lk else "; lockstep (the Python step at the C's inputs) relative u "
                          f"{num(lk['u'], '.1e')}, z_next {num(lk['z_next'], '.1e')}, "
                          f"m_next {num(lk['m_next'], '.1e')}"))
        if d.get("closed_loop_mse_c") is not None:
            out.append(f"tracking MSE of the closed loop: C ({self.precision}) {num(d['closed_loop_mse_c'], '.6e')}, "
                       f"Python (double) {num(d['closed_loop_mse_python'], '.6e')}, relative difference "
                       f"{num(d['closed_loop_mse_rel'], '.1e')}")
        if me := d.get("measured"):
            ob, st = me.get("host_object_bytes") or {}, me.get("host_stack_step_bytes")
            out.append(f"measured on this host: code {ob.get('text', 'n/a')} B text (data {ob.get('data', 'n/a')}, "
                       f"bss {ob.get('bss', 'n/a')}), stack of one step {st if st is not None else 'n/a'} B, instance "
                       f"{me['instance_bytes']} B (work arrays {me['work_bytes']} B), "
                       f"{num(me.get('ns_per_step'), '.0f')} ns per step")
        if p := d.get("pil"):
            same = "bit for bit" if p["bit_equal"] else (
                f"to {num(p['max_rel_y'], '.1e')} relative in y (max |u| difference {num(p['max_abs_u'], '.1e')}; "
                f"first difference at sample {p['first_difference']}: the libm of the target and of the host differ "
                f"in last bits)")
            out.append(f"target u against the host build's, sample by sample: {num(p.get('max_rel_u'), '.1e')} "
                       f"relative to max |u| = {num(p.get('u_scale'), '.4g')} (tolerance "
                       f"{num(p.get('u_tolerance'), '.1e')} = eps {num(p.get('epsilon'), '.2e')} x the loop's "
                       f"sensitivity {num(p.get('u_sensitivity'), '.3g')}: the relative change of u per eps of "
                       "error in u, measured on the host with the plant fed u (1 + eps))")
            cb = p.get("code_bytes") or {}
            out.append(f"target {p['target']}: {p['samples']} samples, the host {self.precision} build's trajectory "
                       f"{same}; code {cb.get('text', 'n/a')} B text (data {cb.get('data', 'n/a')}, bss "
                       f"{cb.get('bss', 'n/a')}), stack high-water mark of the steps "
                       f"{p.get('stack_high_water_bytes') or 'n/a'} B "
                       f"(measured on the target, -O2; -fstack-usage sum {p.get('stack_step_bytes') or 'n/a'} B), "
                       f"{num(p.get('instructions_per_step') or None, '.0f')} instructions per step")
        out.append(f"invalid measurement (NaN) held u, z and m: {'yes' if self.invalid_input_ok else 'NO'}")
        out.append(f"max difference: {num(max(self.max_abs, self.closed_loop_max_abs or 0.0), '.3e')}")
        judged = self.closed_loop_signals or ({} if self.closed_loop_max_rel is None else
                                              {"x, u, w, z": self.closed_loop_max_rel})
        cl = "" if not judged else (f", closed loop {num(max(judged.values()), '.1e')} relative "
                                    f"({', '.join(judged)}; tolerance {num(self.closed_loop_tolerance, '.1e')})")
        bad = self.failed_signals
        out.append(f"C equals Python: {'OK' if not bad else 'FAILED'}: random points {num(self.max_rel, '.1e')} "
                   f"relative (tolerance {num(self.tolerance, '.1e')}){cl}"
                   + (f"; differs: {', '.join(bad)}" if bad else ""))
        end = self.ran_to_end
        if end is None:
            out.append("closed loop ran to the end: not run (no scenario)")
        elif end:
            out.append(f"closed loop ran to the end: yes ({num(self.closed_loop_T, 'g')} s)")
        else:
            out.append(f"closed loop ran to the end: NO (failed at t = "
                       f"{num(d.get('closed_loop_t_end', 0.0), 'g')} s of {num(self.closed_loop_T, 'g')} s)")
        out.append("OK" if self.ok else "FAILED: " + ("; ".join(
            ([f"C differs from Python in {', '.join(bad)}"] if bad else [])
            + (["the closed loop did not run to the end"] if end is False else []))))
        return out
