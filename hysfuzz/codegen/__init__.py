r"""Export a controller as C code (CasADi's code generator plus a small wrapper) and prove that it matches.

:func:`export` writes, for any :class:`~hysfuzz.controllers.Controller`:

- ``<name>_casadi.c/.h``: CasADi-generated C of two functions, both taking the runtime parameters ``p``
  (``hysfuzz.codegen.parameters``: gains, band, Ts... packed from ``<name>_params_t``),

  * ``<name>_cs_law``: ``(x, z, r, s, p) -> u``, the control law (:attr:`Controller.law_function`);
  * ``<name>_cs_step``: ``(z, x, r, m, u_prev, p) -> (z_next, u, m_next)``, one sample of the sampled
    controller under actuator limits (:meth:`Controller.step_function` with limits,
    :meth:`Controller.limited_step_expressions`): the uncompensated command ``v = law(x, z, r, 0)``, the
    direction ``s`` of the detector :meth:`Controller.direction` on v (a play operator of half-width ``band``
    and a boundary layer of ``width``) with its memory ``m = [p, s_prev]``, ``u = law(x, z, r, s)`` clamped to
    the runtime limits ``u_max``, ``du_max``
    (from the held ``u_prev``; ``INFINITY`` for none, :mod:`hysfuzz.controllers.limits`) and the adaptive laws
    integrated over the sample by **explicit Euler**, :math:`z_{k+1} = z_k + h\,\dot z(x_k, z_k, r_k, s_k, u_k)`
    with h the elapsed time dt (or Ts), exactly the simulator's ``sampled`` mode;

- ``<name>.c/.h``: a readable wrapper with a plain API for embedded use (fixed-size arrays, no heap, no
  writable static data): an instance ``<name>_t`` owns state, direction memory, parameters and work arrays;
  ``<name>_init``, ``<name>_set_params``, ``<name>_step``, ``<name>_law``;
- ``main.c``: an example program (closed loop against the scenario's plant when a scenario is given, a
  recorded trajectory read from a file, or a timing loop), ``Makefile``, ``README.md`` (the gcc line),
  ``manifest.json`` (scenario, parameters, versions, work-array sizes);
- with a scenario, ``<name>_plant.c/.h``: the plant and hysteresis over one sample
  (:func:`hysfuzz.simulation.sampled_plant_step`) and the reference, for the example program only.

:func:`verify` compiles the exported code with the system's C compiler, loads it with :mod:`ctypes` and
compares it with the CasADi Functions at random points and, with a scenario, in the closed loop of the
sampled simulation. See ``docs/codegen.md`` for the integration on a microcontroller.

The package: ``exporter`` (:func:`export`), ``parameters`` (the runtime parameters), ``postprocess`` (the one
place CasADi's output is rewritten), ``render`` (the templates in ``templates/``), ``build`` (compiler and
flags), ``ctypes_wrapper`` (:class:`CompiledController`), ``verifier`` (:func:`verify`), ``measure`` (size, stack,
time), ``pil`` (processor-in-the-loop), ``provenance`` and ``report`` (:class:`VerifyReport`).
"""

from . import parameters, postprocess
from .build import (
    CFLAGS,
    CORTEX_M4F,
    PRECISIONS,
    CompileError,
    compile_both,
    compile_library,
    compile_program,
    find_compiler,
    find_compilers,
)
from .ctypes_wrapper import CompiledController
from .exporter import ExportResult, export
from .report import VerifyReport
from .verifier import check_verify, closed_loop_difference, random_points, verify, verify_folder

__all__ = [
    "export", "verify", "verify_folder", "check_verify", "compile_library", "compile_program", "compile_both",
    "find_compiler",
    "find_compilers", "CORTEX_M4F",
    "closed_loop_difference", "random_points", "CompiledController", "parameters", "postprocess", "CompileError",
    "ExportResult", "VerifyReport", "CFLAGS", "PRECISIONS",
]
