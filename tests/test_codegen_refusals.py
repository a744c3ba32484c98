"""``hysfuzz codegen``: a refusal or a failure leaves no files (#23, section 3), and a compiler failure says what
failed (the compiler's exit status and output, or that it wrote nothing), not "cannot write".

Every check (of the export and of --verify) runs before anything is written, and the export is built in a staging
folder (hysfuzz._preflight.staged_folder) that is moved into place only when the export, --verify and the summary
have succeeded: after any refusal or failure, --out does not exist, or is as it was.
"""

from __future__ import annotations

import os
import stat

import pytest
from adversarial_helpers import listing, one_line_error
from cli_helpers import invoke

from hysfuzz import codegen, examples
from hysfuzz.codegen import CompileError, build

CG = ["codegen", "example1"]
VERIFY = ["--verify", "--points", "5", "--T", "0.01"]


@pytest.fixture
def fake_cc(tmp_path_factory, monkeypatch):
    """Make ``$CC`` a script: ``fake_cc(body)`` with a shell body; returns its path."""
    d = tmp_path_factory.mktemp("bin")

    def make(body: str) -> str:
        path = d / "fakecc"
        path.write_text("#!/bin/sh\n" + body + "\n")
        path.chmod(path.stat().st_mode | stat.S_IEXEC)
        monkeypatch.setenv("CC", str(path))
        return str(path)

    return make


# (arguments after `codegen example1 --out DIR`, the fragments of the one-line error)
REFUSALS = {
    "dt": (["--dt", "0"], ["--dt must be positive"]),
    "T": (["--T", "-1", "--verify"], ["--T must be positive"]),
    "points": (["--verify", "--points", "0"], ["--points", "must be a positive integer"]),
    "u_max": (["--u-max", "0"], ["--u-max", "u_max"]),
    "controller": (["--controller", "nope"], ["controller must be one of"]),
    "target without verify": (["--target", "cortex-m4f"], ["--target", "needs --verify"]),
    "T below dt": (["--verify", "--dt", "0.5", "--T", "0.1"], ["--T must be at least one --dt"]),
    "T not whole": (["--verify", "--points", "5", "--T", "0.0015"], ["whole number of dt steps", "T=0.0015"]),
    "too many samples": (["--verify", "--T", "1e9"], ["samples"]),
    "name keyword": (["--name", "int"], ["name must not be a C keyword"]),
    "name reserved": (["--name", "casadi_x"], ["name must not be a name the generated code"]),
    "name not C": (["--name", "9x"], ["name must be a C identifier"]),
}


#: refused as click usage errors (click's format: usage, then "Error: Invalid value for ...")
USAGE = {"points", "u_max", "target without verify"}


@pytest.mark.parametrize("case", list(REFUSALS))
def test_a_refusal_writes_nothing(case, tmp_path):
    extra, fragments = REFUSALS[case]
    args = [*CG, "--out", str(tmp_path / "g"), *extra]
    if case in USAGE:
        r = invoke(args)
        assert r.exit_code == 2 and r.stdout == "" and "Traceback" not in r.stderr, (r.stdout, r.stderr)
        assert all(f in r.stderr for f in fragments), r.stderr
    else:
        one_line_error(args, *fragments)
    assert listing(tmp_path) == []


def test_the_issues_command_exits_2_and_leaves_no_folder(tmp_path):
    """#23: ``codegen example1 --out g --verify --points 5 --T 0.0015`` exited 2 with 10 files in g/."""
    one_line_error([*CG, "--out", str(tmp_path / "g"), "--verify", "--points", "5", "--T", "0.0015"],
                   "--T must be a whole number of dt steps (got T=0.0015, dt=0.001)")
    assert listing(tmp_path) == []


def test_check_verify_refuses_a_horizon_not_a_whole_number_of_samples():
    sc = examples.example1()
    with pytest.raises(Exception, match="whole number of dt steps"):
        codegen.check_verify(sc.controller("iafc"), 1e-3, scenario=sc, n_points=5, T=0.0015)
    codegen.check_verify(sc.controller("iafc"), 1e-3, scenario=sc, n_points=5, T=0.002)  # two samples: fine


def test_a_full_folder_without_force_and_a_locked_one_are_refused(tmp_path):
    (tmp_path / "g").mkdir()
    (tmp_path / "g" / "x.txt").write_text("x")
    one_line_error([*CG, "--out", str(tmp_path / "g")], "has files in it")
    assert listing(tmp_path) == ["g", "g/x.txt"]
    (tmp_path / ".h.hysfuzz-lock").write_text(f"{os.getpid()}\n")  # a live writer holds h
    one_line_error([*CG, "--out", str(tmp_path / "h")], "is being written by process")
    assert listing(tmp_path) == [".h.hysfuzz-lock", "g", "g/x.txt"]


def test_an_out_that_is_a_file_and_a_missing_target_toolchain_are_refused(tmp_path, monkeypatch):
    (tmp_path / "f").write_text("x")
    one_line_error([*CG, "--out", str(tmp_path / "f")], "is a file where a folder goes")
    assert listing(tmp_path) == ["f"]
    monkeypatch.setattr("hysfuzz.codegen.pil.pil_missing", lambda: "qemu-system-arm not found")
    one_line_error([*CG, "--out", str(tmp_path / "g"), *VERIFY, "--target", "cortex-m4f"],
                   "needs the ARM toolchain and QEMU: qemu-system-arm not found")
    assert listing(tmp_path) == ["f"]


def test_no_compiler_is_refused_before_anything_is_written(tmp_path, monkeypatch):
    monkeypatch.setattr(build, "find_compiler", lambda cc=None: None)
    one_line_error([*CG, "--out", str(tmp_path / "g"), *VERIFY], "no C compiler found")
    assert listing(tmp_path) == []


# ------------------------------------------------------------------------------------------------ failures
def test_a_compiler_that_fails_leaves_no_folder_and_is_quoted(tmp_path, fake_cc):
    cc = fake_cc('echo "fakecc: error: cannot open output file: No space left on device" >&2; exit 4')
    msg = one_line_error([*CG, "--out", str(tmp_path / "g"), *VERIFY], f"{cc} ", "failed with exit status 4",
                         "fakecc: error: cannot open output file: No space left on device")
    assert "cannot write" not in msg
    assert listing(tmp_path) == []


def test_a_compiler_that_writes_nothing_is_named_not_cannot_write(tmp_path, fake_cc):
    """#23: a compiler exiting 0 without its output was reported as "cannot write ..._demo"."""
    cc = fake_cc("exit 0")
    msg = one_line_error([*CG, "--out", str(tmp_path / "g"), *VERIFY],
                         f"the C compiler {cc} exited with status 0 but wrote no ")
    assert "cannot write" not in msg
    assert listing(tmp_path) == []


def test_a_failure_with_force_leaves_the_existing_folder_as_it_was(tmp_path, fake_cc):
    g = tmp_path / "g"
    g.mkdir()
    (g / "main.c").write_text("my own main\n")
    (g / "keep.txt").write_text("mine\n")
    fake_cc("exit 1")
    one_line_error([*CG, "--out", str(g), "--force", *VERIFY], "failed with exit status 1", "(no output)")
    assert listing(tmp_path) == ["g", "g/keep.txt", "g/main.c"]
    assert (g / "main.c").read_text() == "my own main\n"


def test_the_build_functions_report_what_the_compiler_did(tmp_path, fake_cc):
    sc = examples.example1()
    res = codegen.export(sc.controller("iafc"), tmp_path / "g", 1e-3, scenario=sc)
    cc = fake_cc("exit 0")
    with pytest.raises(CompileError, match="exited with status 0 but wrote no .*libx.so"):
        build.compile_library(res, tmp_path / "libx.so", cc=cc)
    cc = fake_cc('echo "ld: cannot open output file prog: Permission denied" >&2; exit 1')
    with pytest.raises(CompileError, match="failed with exit status 1:\nld: cannot open output file prog: Permission "
                                           "denied"):
        build.compile_program(res, tmp_path / "prog", cc=cc)
    cc = fake_cc("exit 0")
    os.chmod(cc, 0o644)  # found earlier, no longer runnable
    with pytest.raises(CompileError, match=f"cannot run the C compiler {cc}: Permission denied"):
        build._wait_cc(build._start_cc([cc, "-o", str(tmp_path / "x"), "x.c"]))


def test_a_program_that_cannot_run_is_named(tmp_path, fake_cc, monkeypatch):
    """The example program built but not runnable: "cannot run ...", not "cannot write ..."."""
    sc = examples.example1()
    res = codegen.export(sc.controller("iafc"), tmp_path / "g", 1e-3, scenario=sc)
    real = build.compile_both

    def no_exec(exported, build_dir, **kw):
        lib, prog = real(exported, build_dir, **kw)
        os.chmod(prog, 0o644)
        return lib, prog

    monkeypatch.setattr("hysfuzz.codegen.verifier.compile_both", no_exec)
    with pytest.raises(CompileError, match=r"cannot run the compiled example program .*example1_iafc_demo: "
                                           r"Permission denied"):
        codegen.verify(sc.controller("iafc"), res, scenario=sc, n_points=5, T=0.01)


def test_an_os_error_no_check_foresaw_names_the_path_and_reason_not_a_write(tmp_path, monkeypatch):
    """The CLI's last resort for an OSError does not guess the action ("cannot write" pointed at the wrong cause)."""
    import errno

    def broken(*a, **k):
        raise OSError(errno.EIO, os.strerror(errno.EIO), "/dev/odd")

    monkeypatch.setattr(codegen, "export", broken)
    msg = one_line_error([*CG, "--out", str(tmp_path / "g")], f"error: /dev/odd: {os.strerror(errno.EIO)}")
    assert "cannot write" not in msg
