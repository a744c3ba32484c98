"""Closed-loop simulation in two modes, continuous (CVODES) and sampled (zero-order hold), and its result.

Both modes are honest about du/dt, which (2), (20) and (27) need (``docs/direction.md``):

- ``continuous``: the hysteresis input is an actuator state, ``tau du/dt = u_cmd - u``, so du/dt is a function
  of the state. The controller's sgn(du/dt) is the continuous form of the sampled direction detector: a play
  operator p of half-width ``direction_band`` on the uncompensated command v, relaxed with time constant
  ``tau_s`` (``tau_s p' = clip(p, v - band, v + band) - p``), and ``s = sat((v - p) / width)`` with the
  controller's ``direction_width`` (see :mod:`hysfuzz.controllers.base`). Plant, hysteresis state, actuator,
  adaptive parameters and the filter form one CasADi ODE integrated by CVODES (BDF, Newton) on an output grid.
- ``sampled``: the controller runs every Ts with a zero-order hold; sgn(du/dt) is the same detector at the
  sample times (the exact play, :meth:`hysfuzz.Controller.direction`); the hysteresis jumps by
  its exact update over that increment; the plant is integrated between samples by fixed-step RK4 with the
  hysteresis output held; the adaptive laws advance by explicit Euler. The whole run is one CasADi
  ``mapaccum`` of the step; this is exactly what the exported C code runs.

Speed: the closed-loop Functions and integrators are built once per (plant, reference, controller, settings) and
reused by later calls (:func:`clear_cache` forgets them). The sampled loop is compiled to C when a compiler is
found (:mod:`hysfuzz.simulation.compiled`: CasADi code generation of one sample plus a driver loop, cached on disk
by a hash of the source) and gives the VM's numbers to rounding; :func:`use_compiled_loop` (``False``) chooses the
CasADi virtual machine instead. The continuous mode solves CVODES's Newton systems with a dense LU and, for runs
of at least 5000 output steps, compiles its right-hand side, Jacobian and recorded signals (CasADi jit, cached on
disk); ``use_compiled_loop(False)`` keeps it in the virtual machine too.

Modules: :mod:`~hysfuzz.simulation.run` (:func:`simulate`, the runner cache), :mod:`~hysfuzz.simulation.result`
(:class:`SimulationResult`), :mod:`~hysfuzz.simulation.loop` (the state layout shared by both modes),
:mod:`~hysfuzz.simulation.continuous`, :mod:`~hysfuzz.simulation.sampled` (with :func:`sampled_plant_step` and
:func:`use_compiled_loop`), :mod:`~hysfuzz.simulation.compiled` (the sampled loop compiled to C) and
:mod:`~hysfuzz.simulation.batched` (B runs of one sampled loop, vectorised across runs, for sweeps).
"""

from __future__ import annotations

from .result import SimulationResult, check_grid
from .run import MODES, check_size, clear_cache, simulate
from .sampled import compiled_loop_setting, sampled_plant_step, use_compiled_loop

__all__ = ["simulate", "sampled_plant_step", "SimulationResult", "MODES", "clear_cache", "check_grid",
           "use_compiled_loop", "compiled_loop_setting", "check_size"]
