"""The one place where CasADi's generated C is changed after generation (nowhere else touches it).

CasADi 3.x writes C that gcc accepts but that fails the strict flags of :data:`hysfuzz.codegen.CFLAGS`
with clang or in single precision. :func:`fix_casadi_source` rewrites, line by line and only these forms:

1. unused arguments of the generated functions: ``(void)arg; ...`` added (``-Wextra -Werror``);
2. reals used as truth values, ``w[i]?a:b``, ``!w[i]`` and ``w[i]||w[j]`` (``&&``), become ``w[i]!=0?a:b``,
   ``w[i]==0`` and ``w[i]!=0||w[j]!=0`` (clang's
   ``-Wfloat-conversion``, "implicit conversion turns floating-point number into bool");
3. single precision only: the double literals (``1.0000000000000001e-01``) become float literals of the same
   float value (``0.100000001F``), and the libm calls (``exp``, ``tanh``, ``fabs``, ``fmax``...) their float
   versions (``expf``...), so that nothing is promoted to double (``-Wdouble-promotion``, ``-Wconversion``) and
   no special compiler flag is needed;
4. CasADi's ``#define casadi_inf INFINITY`` (an infinity in the expressions, e.g. the test "no actuator limit"
   of the step) becomes ``((casadi_real)INFINITY)``: math.h's INFINITY is a float, which a double export
   would otherwise promote implicitly (clang's ``-Wdouble-promotion``).

5. CasADi's helpers (``casadi_fabs``, ``casadi_fmax``...) are made ``static`` and the file includes its own
   header, so that every external function has a prototype in scope (``-Wmissing-prototypes``);
6. :func:`prefix_casadi_names`: CasADi's own names (``casadi_real``, ``casadi_int``, ``casadi_f0``,
   ``casadi_fmax``, ``casadi_inf``..., the macro ``CASADI_PREFIX``) get the file's prefix
   (``example1_iafc_casadi_real``...), so that a float and a double export, or two exports, can share one
   translation unit (a unity build) without a macro of one silently redefining the other's type.

Each rewrite is checked by compiling every exported file with gcc and clang under those flags (the tests).
"""

from __future__ import annotations

import re

import numpy as np

__all__ = ["fix_casadi_source", "prefix_casadi_names", "LIBM"]

#: libm functions CasADi may call, with a float version name + "f"
LIBM = ("exp", "log", "sqrt", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
        "asinh", "acosh", "atanh", "fabs", "fmax", "fmin", "floor", "ceil", "pow", "fmod", "erf", "log1p",
        "expm1", "copysign", "hypot", "cbrt", "round", "trunc")

_SIG = re.compile(
    r"^((?:static |CASADI_SYMBOL_EXPORT )?int \w+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
    r"casadi_real\* w, int mem\) ?\{\n)", re.M)
_RELEASE = re.compile(r"^(CASADI_SYMBOL_EXPORT void \w+_(?:release|decref|incref)\(int mem\) \{\n)", re.M)
_TRUTH = re.compile(r"\((w\[\d+\])\?")
_NOT = re.compile(r"\(!(w\[\d+\])\)")
_LOGIC = re.compile(r"\((w\[\d+\])(\|\||&&)(w\[\d+\])\)")
_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
_CALL = re.compile(r"\b(" + "|".join(LIBM) + r")\(")


def _float_literal(m: re.Match[str]) -> str:
    s = f"{float(np.float32(float(m.group(1)))):.9g}"
    if not any(ch in s for ch in ".einf"):
        s += "."
    return s + "F"


_HELPER = re.compile(r"^(casadi_real casadi_\w+\()", re.M)


def fix_casadi_source(text: str, precision: str = "double", header: str | None = None) -> str:
    """CasADi's generated ``.c`` text with the rewrites of the module docstring (``precision`` "double"/"float";
    ``header`` the file's own header, included so that every external function has its prototype)."""
    text = _HELPER.sub(r"static \1", text)  # casadi_fabs, casadi_fmax...: file-local helpers, not external
    if header is not None:
        text = text.replace("#include <math.h>\n", f'#include <math.h>\n\n#include "{header}"\n', 1)
    text = _SIG.sub(r"\1  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n", text)
    text = _RELEASE.sub(r"\1  (void)mem;\n", text)
    text = text.replace("#define casadi_inf INFINITY\n", "#define casadi_inf ((casadi_real)INFINITY)\n")
    out = []
    for line in text.splitlines(keepends=True):
        code = line.lstrip()
        if code.startswith(("w[", "if (res[", "casadi_real", "return")) or "=" in code and "w[" in code:
            line = _TRUTH.sub(r"(\1!=0?", line)
            line = _NOT.sub(r"(\1==0)", line)
            line = _LOGIC.sub(r"(\1!=0\2\3!=0)", line)
            if precision == "float" and not code.startswith(("/*", "*", "#")):
                line = _CALL.sub(lambda m: m.group(1) + "f(", _LITERAL.sub(_float_literal, line))
        elif precision == "float" and code.startswith("return f") and "(x, y)" in code:
            line = _CALL.sub(lambda m: m.group(1) + "f(", line)
        out.append(line)
    return "".join(out)


_CASADI_NAME = re.compile(r"(?<![\w])casadi_(\w+)")
_CASADI_PREFIX = re.compile(r"\bCASADI_PREFIX\b")


def prefix_casadi_names(text: str, prefix: str) -> str:
    """``text`` (a CasADi-generated ``.c`` or ``.h``) with CasADi's names ``casadi_X`` made ``<prefix>_X`` and its
    macro ``CASADI_PREFIX`` made ``<PREFIX>_PREFIX`` (``prefix`` the file's stem, e.g. ``example1_iafc_casadi``)."""
    text = _CASADI_NAME.sub(lambda m: f"{prefix}_{m.group(1)}", text)
    return _CASADI_PREFIX.sub(f"{prefix.upper()}_PREFIX", text)
