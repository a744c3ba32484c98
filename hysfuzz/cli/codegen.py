"""``hysfuzz codegen``: C code of a controller, optionally compiled and verified."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from ._sensor_options import sensor_options
from .base import SCENARIO_METAVAR, Summary, load_scenario_arg, main

#: why codegen refuses the output-feedback options (they exist so that the three verbs take the same ones)
NO_OBSERVER = "the C export does not carry an observer yet: docs/output-feedback.md"


@main.command()
@click.argument("example", metavar=SCENARIO_METAVAR, required=False)
@click.option("--controller", "controller", default="iafc", show_default=True,
              help="Controller of the example to export (iafc, abc).")
@click.option("--dt", "sample_time", type=float, default=1e-3, show_default=True,
              help="Sample time Ts (s) the step function is generated for.")
@click.option("--out", "out", type=click.Path(), default=None, help="Output directory (required unless --verify-only).")
@click.option("--name", "name", default=None,
              help="C prefix of the API and files (default: EXAMPLE_CONTROLLER, e.g. example1_iafc).")
@click.option("--force", is_flag=True, help="Write into an output directory that has files in it.")
@click.option("--verify", "do_verify", is_flag=True,
              help="Compile the code and compare it with the CasADi Functions and the sampled simulation.")
@click.option("--precision", type=click.Choice(["double", "float"]), default="double", show_default=True,
              help="C type of every real in the exported code (float: float literals and float libm).")
@click.option("--points", type=int, default=1000, show_default=True, help="Random points for --verify.")
@click.option("--T", "horizon", type=float, default=None,
              help="Closed-loop horizon (s) of --verify [default: the example's, 20].")
@click.option("--u-max", "u_max", type=float, default=None,
              help="Actuator saturation of the exported step's default parameters (units of u; inf: none) "
                   "[default: the example's u_max]; --verify compares with the example run with this bound.")
@click.option("--target", "target", type=click.Choice(["cortex-m4f"]), default=None,
              help="With --verify: also run the closed loop on an emulated Cortex-M4F (QEMU mps2-an386).")
@click.option("--verify-only", "verify_only", type=click.Path(), default=None, metavar="DIR",
              help="Re-check an existing export folder (edited by hand, say) against the scenario and parameters "
                   "of its manifest.json, without exporting; with --target also on the emulated target.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@sensor_options
@click.pass_context
def codegen(ctx: click.Context, example: str | None, controller: str, sample_time: float, out: str | None,
            name: str | None, force: bool, do_verify: bool, precision: str, points: int, horizon: float | None,
            u_max: float | None, target: str | None, as_json: bool, verify_only: str | None, **feedback: Any) -> None:
    """Export a controller of EXAMPLE as C code (CasADi code generator plus a plain C wrapper).

    EXAMPLE is example1, example2, example3 or your own FILE.py:FUNCTION / package.module:FUNCTION.

    Example: hysfuzz codegen example1 --controller iafc --out gen/ --verify
    """
    from .. import codegen as _codegen
    from .._preflight import check_folder
    from .._validate import positive
    from ..errors import ParameterError

    given = [p for p in ctx.command.params if p.name in feedback
             and ctx.get_parameter_source(p.name) not in (None, click.core.ParameterSource.DEFAULT)]
    if given:  # before anything else, nothing written
        raise ParameterError(f"{max(given[0].opts, key=len)} (output feedback): {NO_OBSERVER}")
    if verify_only is not None:
        if example is not None or out is not None:
            raise click.UsageError("--verify-only DIR takes no EXAMPLE and no --out (the folder's manifest names them)")
        _verify_only(verify_only, points, horizon, target, as_json)
        return
    if example is None or out is None:
        raise click.UsageError("EXAMPLE and --out are required (or --verify-only DIR)")

    positive("--dt", sample_time)
    if horizon is not None:
        positive("--T", horizon)
    check_folder(out, name="--out")  # before any work (the export's own checks: hysfuzz.codegen)
    if points < 1:
        raise click.BadParameter(f"must be a positive integer (got {points})", param_hint="--points")
    sc = load_scenario_arg(example)
    if u_max is not None:  # the example with this bound: the export's default and verify's reference
        try:
            sc = sc.replace(u_max=u_max)
        except ParameterError as e:
            raise click.BadParameter(str(e), param_hint="--u-max") from None
    ctrl = sc.controller(controller)
    if target is not None and not do_verify:
        raise click.BadParameter("needs --verify", param_hint="--target")
    T_cl = sc.T if horizon is None else horizon
    if do_verify and T_cl < sample_time:
        raise ParameterError(f"--T must be at least one --dt for --verify (got --T {T_cl:g}, --dt {sample_time:g})")
    if do_verify:  # every check of --verify before anything is written
        _codegen.check_verify(ctrl, sample_time, scenario=sc, n_points=points, T=horizon, precision=precision,
                              target=target)
    import dataclasses
    import shlex
    import sys

    cmd = "hysfuzz " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["codegen"] else None
    summary = Summary(as_json)
    reports: list[Any] = []

    def finish(staged: Any) -> None:  # the files are still staged: a failure here leaves --out as it was
        rep = _codegen.verify(ctrl, staged, scenario=sc, n_points=points, T=horizon, target=target) \
            if do_verify else None
        reports.append(rep)
        final = dataclasses.replace(staged, out_dir=Path(out))  # what is printed: where the files will be
        summary.render(lambda: {"out": str(final.out_dir), "files": final.files, "sizes": final.sizes,
                                "verify": rep.to_dict() if rep else None},
                       lambda: _lines(final, rep))

    _codegen.export(ctrl, out, sample_time, name, scenario=sc, force=force, precision=precision, invocation=cmd,
                    before_commit=finish)
    summary.echo()
    if reports[0] is not None and not reports[0].ok:  # a failed verify: the files stay, to be looked at
        raise SystemExit(1)


def _verify_only(folder: str, points: int, horizon: float | None, target: str | None, as_json: bool) -> None:
    """``--verify-only DIR``: the folder's verification report; exit status 1 when it differs."""
    from .. import codegen as _codegen

    if points < 1:
        raise click.BadParameter(f"must be a positive integer (got {points})", param_hint="--points")
    rep = _codegen.verify_folder(folder, n_points=points, T=horizon, target=target)
    summary = Summary(as_json)
    summary.render(lambda: {"verify_only": str(folder), "verify": rep.to_dict()},
                   lambda: [f"verified {folder} as it is (nothing written)", *rep.lines()])
    summary.echo()
    if not rep.ok:
        raise SystemExit(1)


def _lines(res: Any, rep: Any) -> list[str]:
    """The plain-text summary of an export (and of its verification, when one ran)."""
    st = res.sizes["step"]
    return [f"wrote {len(res.files)} files to {res.out_dir}: {', '.join(res.files)}",
            f"step work arrays: sz_w={st['sz_w']} reals, sz_iw={st['sz_iw']}, sz_arg={st['sz_arg']}, "
            f"sz_res={st['sz_res']}, all in the instance {res.name}_t; {res.sizes['n_params']} runtime "
            f"parameters ({res.manifest['precision']})",
            f"build: cd {res.out_dir} && make",
            *(rep.lines() if rep is not None else [])]
