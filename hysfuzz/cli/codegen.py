"""``hysfuzz codegen``: C code of a controller, optionally compiled and verified."""

from __future__ import annotations

import json

import click

from .base import main


@main.command()
@click.argument("example")
@click.option("--controller", "controller", default="iafc", show_default=True,
              help="Controller of the example to export (iafc, abc).")
@click.option("--sample-time", "sample_time", type=float, default=1e-3, show_default=True,
              help="Sample time Ts (s) the step function is generated for.")
@click.option("--out", "out", type=click.Path(file_okay=False), required=True, help="Output directory.")
@click.option("--name", "name", default=None, help="C prefix of the API and files (default: the controller name).")
@click.option("--force", is_flag=True, help="Write into an output directory that has files in it.")
@click.option("--verify", "do_verify", is_flag=True,
              help="Compile the code and compare it with the CasADi Functions and the sampled simulation.")
@click.option("--precision", type=click.Choice(["double", "float"]), default="double", show_default=True,
              help="C type to compile with for --verify (-Dcasadi_real=float).")
@click.option("--points", type=int, default=1000, show_default=True, help="Random points for --verify.")
@click.option("--horizon", type=float, default=None,
              help="Closed-loop horizon (s) of --verify (default: the example's T).")
@click.option("--u-max", "u_max", type=float, default=float("inf"), show_default=True,
              help="Actuator saturation of the exported step (units of u); only inf (none) on this version.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def codegen(example: str, controller: str, sample_time: float, out: str, name: str | None, force: bool,
            do_verify: bool, precision: str, points: int, horizon: float | None, u_max: float,
            as_json: bool) -> None:
    """Export a controller of EXAMPLE as C code (CasADi code generator plus a plain C wrapper).

    Example: hysfuzz codegen example1 --controller iafc --out gen/ --verify
    """
    from .. import codegen as _codegen
    from .. import examples as _examples
    from .._validate import positive

    positive("sample-time", sample_time)
    if horizon is not None:
        positive("horizon", horizon)
    if points < 1:
        raise click.BadParameter(f"must be a positive integer (got {points})", param_hint="--points")
    if u_max != float("inf"):
        raise click.BadParameter("the C export does not clamp the input yet (#16): only inf (no bound); the "
                                 "verification runs the example without its bound", param_hint="--u-max")
    sc = _examples.get(example, u_max=u_max)
    ctrl = sc.controller(controller)
    res = _codegen.export(ctrl, out, sample_time, name, scenario=sc, force=force)
    rep = _codegen.verify(ctrl, res, scenario=sc, n_points=points, T=horizon,
                           precision=precision) if do_verify else None
    if as_json:
        click.echo(json.dumps({"out": str(res.out_dir), "files": res.files, "sizes": res.sizes,
                               "verify": rep.to_dict() if rep else None}))
    else:
        click.echo(f"wrote {len(res.files)} files to {res.out_dir}: {', '.join(res.files)}")
        st = res.sizes["step"]
        b = res.sizes["bytes_double_32bit"]
        click.echo(f"step work arrays: sz_w={st['sz_w']} reals, sz_iw={st['sz_iw']}, sz_arg={st['sz_arg']}, "
                   f"sz_res={st['sz_res']}; memory {b['static']} B static + {b['state']} B state (double)")
        click.echo(f"build: cd {res.out_dir} && make")
        if rep is not None:
            for line in rep.lines():
                click.echo(line)
    if rep is not None and not rep.ok:
        raise SystemExit(1)
