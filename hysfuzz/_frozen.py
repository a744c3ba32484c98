"""Immutable design objects: frozen after construction, with a value key (issue #12).

Plants, references, fuzzy bases, hysteresis models and controllers are *values*: everything they hold is
computed from the constructor's arguments by the constructor, once. The metaclass :class:`FrozenMeta`

- records the constructor's arguments (defaults applied) in ``_init_args``, which :meth:`Frozen.replace` uses to
  build a changed copy through the constructor again (so no derived quantity can be left stale);
- freezes the object when the outermost constructor returns: assigning or deleting an attribute raises
  :class:`ImmutableError`, and every numpy array it holds (also inside tuples, lists and dicts) is made
  read-only for good (:func:`readonly`: not even ``setflags(write=True)`` makes it writeable again), so
  ``ctrl.k[0] = 5`` raises too; the recorded arguments are frozen copies (:func:`_freeze_argument`), so the
  caller's own list or array, changed later, changes neither the key nor what ``replace`` builds.

Caches of derived CasADi Functions (``functools.cached_property``) still fill in lazily: they write the instance
``__dict__`` directly, which the guard allows (a cache is a pure function of the frozen value).

:attr:`Frozen.key` is a stable hash of the value (SHA-256 of a canonical encoding of the constructor's
arguments; CasADi callables are keyed by the serialisation of the expression they built, never by identity), so
two objects built separately from equal arguments have equal keys, and any change of a parameter changes it.
``==`` and ``hash`` compare keys.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import numbers
from abc import ABCMeta
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from .errors import ImmutableError, ParameterError

__all__ = ["Frozen", "FrozenMeta", "ImmutableError", "FrozenDict", "value_key", "readonly"]

_FROZEN_FLAG = "_hysfuzz_frozen"



def _locked(a: np.ndarray) -> bool:
    """Whether ``a`` is read-only for good: no array on its chain of bases is writeable or can be made so, the
    memory at its root being an immutable ``bytes`` object (what :func:`readonly` builds)."""
    b: Any = a
    while isinstance(b, np.ndarray):
        if b.flags.writeable:
            return False
        b = b.base
    return isinstance(b, bytes)


def readonly(a: Any) -> Any:
    """A read-only version of a numpy array that cannot be made writeable again, else ``a`` itself.

    A read-only array that owns its memory can be switched back with ``a.setflags(write=True)`` (and so can its
    ``base``), which would let a caller change a frozen object's value behind its key and behind the CasADi
    Functions built from it (issue #23). The array returned here is a copy whose memory is an immutable
    ``bytes`` object: numpy refuses ``setflags(write=True)`` on it and on every array on its chain of bases
    (ValueError). Object arrays (no byte buffer) get a copy per call of this function, flagged read-only.
    """
    if not isinstance(a, np.ndarray) or _locked(a):
        return a
    if a.dtype.hasobject:
        a = a.copy()
        a.setflags(write=False)
        return a
    c = np.ascontiguousarray(a)
    return np.frombuffer(c.tobytes(), dtype=c.dtype).reshape(c.shape)


def _freeze_value(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return readonly(v)
    if isinstance(v, tuple) and any(isinstance(e, np.ndarray) for e in v):
        return tuple(_freeze_value(e) for e in v)
    if isinstance(v, list):
        return tuple(_freeze_value(e) for e in v) if any(isinstance(e, np.ndarray) for e in v) else v
    return v


class FrozenDict(dict):
    """A dict that refuses changes (picklable, unlike :class:`types.MappingProxyType`)."""

    def _refuse(self, *args: Any, **kwargs: Any) -> None:
        raise ImmutableError(
            "this mapping belongs to a frozen design object and cannot be changed; build a new object with "
            "replace(...) (e.g. scenario.replace(controllers={**sc.controllers, 'iafc': new}))"
        )

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _refuse  # type: ignore[assignment]
    __ior__ = _refuse  # type: ignore[assignment]

    def __reduce__(self) -> tuple:
        return (FrozenDict, (dict(self),))

    def __copy__(self) -> FrozenDict:
        return self

    def __deepcopy__(self, memo: dict) -> FrozenDict:
        import copy

        return FrozenDict({k: copy.deepcopy(v, memo) for k, v in self.items()})

    def __hash__(self) -> int:  # type: ignore[override]
        return hash(value_key(dict(self)))


def freeze_mapping(m: Mapping[str, Any]) -> FrozenDict:
    """A :class:`FrozenDict` of ``m`` with nested dicts frozen too, lists tuples and arrays read-only."""
    return _freeze_argument(m)


def _freeze_argument(v: Any) -> Any:
    """A constructor argument as the object records it: arrays read-only copies (:func:`readonly`), lists and
    tuples tuples, dicts :class:`FrozenDict`, all the way down. The caller's own list, dict or array stays
    theirs and writeable; changing it later can change neither the object's :attr:`~Frozen.key` nor what
    :meth:`~Frozen.replace` builds."""
    if isinstance(v, np.ndarray):
        return readonly(v)
    if isinstance(v, (list, tuple)) and type(v) in (list, tuple):
        return tuple(_freeze_argument(e) for e in v)
    if isinstance(v, Mapping):
        return FrozenDict({k: _freeze_argument(e) for k, e in v.items()})
    return v


# ------------------------------------------------------------------------------------------- value keys
def _encode(v: Any, out: list[bytes]) -> None:
    """Append a canonical, type-tagged encoding of ``v`` to ``out`` (raises TypeError for unknown values)."""
    if isinstance(v, Frozen):
        out.append(b"O" + v.key.encode())
    elif v is None:
        out.append(b"N")
    elif isinstance(v, (bool, np.bool_)):
        out.append(b"B1" if v else b"B0")
    elif isinstance(v, numbers.Integral):  # 1 and 1.0 are one value (exactly representable ints as floats)
        i = int(v)
        out.append(b"F" + repr(float(i)).encode() if abs(i) < 2**53 else b"I" + str(i).encode())
    elif isinstance(v, numbers.Real):
        f = float(v)
        out.append(b"F" + (repr(f).encode() if math.isfinite(f) else str(f).encode()))
    elif isinstance(v, numbers.Complex):
        out.append(b"C" + repr(complex(v)).encode())
    elif isinstance(v, str):
        out.append(b"S" + str(len(v)).encode() + b":" + v.encode())
    elif isinstance(v, bytes):
        out.append(b"Y" + str(len(v)).encode() + b":" + v)
    elif isinstance(v, np.ndarray):
        if v.dtype.kind in "biuf":
            a = np.ascontiguousarray(v, dtype=float)
            out.append(b"A" + str(a.shape).encode() + b":" + a.tobytes())
        else:
            out.append(b"L(")
            for e in v.ravel().tolist():
                _encode(e, out)
            out.append(b")" + str(v.shape).encode())
    elif isinstance(v, (ca.SX, ca.MX, ca.DM)):
        out.append(b"X" + ca.SX(v).serialize().encode() if not isinstance(v, ca.MX) else b"M" + str(v).encode())
    elif isinstance(v, (list, tuple)):
        # numeric sequences and arrays of the same numbers give one key (k=[10, 1] == k=np.array([10., 1.]))
        try:
            a = np.asarray(v)
        except (ValueError, TypeError):
            a = None
        if a is not None and a.dtype.kind in "biuf" and a.size:
            _encode(a, out)
            return
        out.append(b"L(")
        for e in v:
            _encode(e, out)
        out.append(b")")
    elif isinstance(v, Mapping):
        out.append(b"D(")
        for k in sorted(v, key=str):
            _encode(str(k), out)
            _encode(v[k], out)
        out.append(b")")
    elif hasattr(v, "__dataclass_fields__"):  # small frozen dataclasses (Projection, Modification)
        out.append(b"K" + type(v).__qualname__.encode() + b"(")
        for nm in v.__dataclass_fields__:
            _encode(nm, out)
            _encode(getattr(v, nm), out)
        out.append(b")")
    else:
        raise TypeError(
            f"cannot form a value key of {type(v).__name__} {v!r}: design objects hold numbers, arrays, strings, "
            "CasADi expressions and other design objects"
        )


def value_key(v: Any) -> str:
    """SHA-256 (hex) of the canonical encoding of ``v`` (see the module docstring)."""
    out: list[bytes] = []
    _encode(v, out)
    return hashlib.sha256(b"\x00".join(out)).hexdigest()


# ------------------------------------------------------------------------------------------- the base
_SIGNATURES: dict[type, inspect.Signature] = {}


def _signature(cls: type) -> inspect.Signature:
    sig = _SIGNATURES.get(cls)
    if sig is None:
        sig = _SIGNATURES[cls] = inspect.signature(cls.__init__)
    return sig


_PLANS: dict[type, tuple | None] = {}
_NO_DEFAULT = inspect.Parameter.empty


def _plan(cls: type) -> tuple | None:
    """``(names, number of positional ones, defaults)`` of a constructor without ``*args``, ``**kwargs`` or
    positional-only parameters (None otherwise): what :func:`_fast_arguments` needs."""
    if cls not in _PLANS:
        params = list(_signature(cls).parameters.values())[1:]  # without self
        P = inspect.Parameter
        if any(p.kind in (P.VAR_POSITIONAL, P.VAR_KEYWORD, P.POSITIONAL_ONLY) for p in params):
            _PLANS[cls] = None
        else:
            npos = sum(1 for p in params if p.kind is P.POSITIONAL_OR_KEYWORD)
            _PLANS[cls] = (tuple(p.name for p in params), npos, {p.name: p.default for p in params})
    return _PLANS[cls]


def _fast_arguments(cls: type, args: tuple, kwargs: dict) -> dict[str, Any] | None:
    """The constructor's arguments with the defaults applied, in the signature's order: what
    ``inspect.Signature.bind(...).apply_defaults()`` gives, without its cost (a sweep builds four objects a
    run); None where the plain rule is needed (a signature with ``*args``/``**kwargs``, an unknown name)."""
    plan = _plan(cls)
    if plan is None:
        return None
    names, npos, defaults = plan
    if len(args) > npos:
        return None
    given = dict(zip(names[: len(args)], args, strict=True))
    for k, v in kwargs.items():
        if k in given or k not in defaults:
            return None
        given[k] = v
    out = {}
    for nm in names:
        if nm in given:
            out[nm] = given[nm]
        elif defaults[nm] is _NO_DEFAULT:
            return None
        else:
            out[nm] = defaults[nm]
    return out


class FrozenMeta(ABCMeta):
    """Records the constructor's arguments and freezes the object when the outermost constructor returns."""

    def __call__(cls, *args: Any, **kwargs: Any) -> Any:
        obj = super().__call__(*args, **kwargs)
        if not obj.__dict__.get(_FROZEN_FLAG, False):
            fast = _fast_arguments(cls, args, kwargs)
            if fast is not None:
                obj.__dict__.setdefault("_init_args", fast)
                obj._freeze()
                return obj
            try:
                bound = _signature(cls).bind(obj, *args, **kwargs)
            except TypeError:  # pragma: no cover - the constructor accepted them, so bind does too
                bound = None
            if bound is not None:
                bound.apply_defaults()
                params = dict(bound.arguments)
                params.pop(next(iter(params)))  # self
                sig = _signature(cls).parameters
                for nm, p in sig.items():  # flatten **kwargs into the named arguments
                    if p.kind is inspect.Parameter.VAR_KEYWORD and nm in params:
                        params.update(params.pop(nm))
                obj.__dict__.setdefault("_init_args", params)
            obj._freeze()
        return obj


class Frozen(metaclass=FrozenMeta):
    """Base of the immutable design objects (module docstring)."""

    _init_args: dict[str, Any]

    def _freeze(self) -> None:
        d = self.__dict__
        if "_init_args" in d:
            d["_init_args"] = {nm: _freeze_argument(v) for nm, v in d["_init_args"].items()}
        for nm, v in list(d.items()):
            # arrays, and the tuples and lists that may hold them (_freeze_value); other values are kept as they are
            if nm != "_init_args" and isinstance(v, (np.ndarray, tuple, list)):
                d[nm] = _freeze_value(v)
        d[_FROZEN_FLAG] = True

    def __setattr__(self, name: str, value: Any) -> None:
        if self.__dict__.get(_FROZEN_FLAG, False):
            raise ImmutableError(
                f"{type(self).__name__} is immutable: cannot set {name!r}; build a changed copy with "
                f"replace({name}=...) so that every derived quantity is computed again"
            )
        object.__setattr__(self, name, value)

    def __delattr__(self, name: str) -> None:
        if self.__dict__.get(_FROZEN_FLAG, False):
            raise ImmutableError(f"{type(self).__name__} is immutable: cannot delete {name!r}")
        object.__delattr__(self, name)

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if state.get(_FROZEN_FLAG, False):
            self.__dict__[_FROZEN_FLAG] = False
            self._freeze()  # arrays come back from a pickle writeable

    def _template(self) -> Any:
        """An unfrozen shallow copy without a value key, for :meth:`hysfuzz.Controller.parametric` only.

        The caller sets the attributes it substitutes, re-derives what depends on them and freezes the copy
        again; the copy is a symbolic template, not a design value, so :attr:`key` refuses it.
        """
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.__dict__[_FROZEN_FLAG] = False
        new.__dict__["_hysfuzz_template"] = True
        new.__dict__.pop("_value_key", None)
        return new

    # -- the value ----------------------------------------------------------------------------------------------
    def _key_fields(self) -> dict[str, Any]:
        """What the value key hashes: by default the constructor's arguments (callables must be overridden)."""
        return dict(self._init_args)

    @property
    def key(self) -> str:
        """Stable hash (SHA-256, hex) of the object's value: equal for equal constructor arguments."""
        if self.__dict__.get("_hysfuzz_template"):
            raise ImmutableError(
                f"this {type(self).__name__} is a symbolic template (Controller.parametric) and has no value key; "
                "use replace(...) for a design value"
            )
        k = self.__dict__.get("_value_key")
        if k is None:
            k = value_key({"type": f"{type(self).__module__}.{type(self).__qualname__}", **self._key_fields()})
            self.__dict__["_value_key"] = k
        return k

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if not isinstance(other, Frozen) or type(other) is not type(self):
            return NotImplemented
        try:
            return self.key == other.key
        except (TypeError, ImmutableError):
            return False

    def __hash__(self) -> int:
        try:
            return hash(self.key)
        except (TypeError, ImmutableError):
            return id(self)

    def replace(self, **changes: Any) -> Any:
        """A copy with some constructor arguments changed, built (and validated) by the constructor again."""
        args = dict(self._init_args)
        unknown = set(changes) - set(args)
        if unknown:
            raise ParameterError(
                f"{type(self).__name__}.replace got unknown parameter(s) {sorted(unknown)}; known: {sorted(args)}"
            )
        args.update(changes)
        return _call_with(type(self), args)


def _call_with(cls: type, args: dict[str, Any]) -> Any:
    """Call ``cls`` with ``args`` split into positional-only, positional and keyword arguments."""
    sig = _signature(cls).parameters
    pos: list[Any] = []
    kw: dict[str, Any] = {}
    for nm, p in list(sig.items())[1:]:
        if nm not in args:
            continue
        if p.kind is inspect.Parameter.POSITIONAL_ONLY:
            pos.append(args.pop(nm))
        elif p.kind is inspect.Parameter.VAR_POSITIONAL:
            pos.extend(args.pop(nm))
    kw = args
    return cls(*pos, **kw)
