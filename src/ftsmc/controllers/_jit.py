"""Scalar helpers shared by the compiled laws (numba), the options they are compiled with, and
:func:`njit`, numba's ``njit`` deferred to first use so that ``import ftsmc`` does not import numba."""

from __future__ import annotations

import functools
import math
import sys
from typing import Any, Callable

import numpy as np

#: numba options of every kernel: cached on disk, no GIL, strict IEEE arithmetic (bitwise reproducible)
JIT = dict(cache=True, nogil=True, fastmath=False)


class LazyJit:
    """A function for ``numba.njit``, compiled on first use. Every ``LazyJit`` becomes its numba
    dispatcher at once (:func:`materialize`), and the references modules and classes hold to it are
    replaced by the dispatcher, so that numba, compiling a kernel, finds dispatchers in its globals."""

    _all: list["LazyJit"] = []

    def __init__(self, py_func: Callable[..., Any], options: dict[str, Any]) -> None:
        functools.update_wrapper(self, py_func)
        self.py_func = py_func
        self.options = dict(options)
        self.dispatcher: Any = None
        LazyJit._all.append(self)

    def __call__(self, *args: Any) -> Any:
        return materialize(self)(*args)

    def __getattr__(self, name: str) -> Any:  # overloads, compile, … of the dispatcher
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(materialize(self), name)

    def __repr__(self) -> str:
        return f"<ftsmc lazy njit {self.__module__}.{self.__qualname__}>"


def njit(**options: Any) -> Callable[[Callable[..., Any]], LazyJit]:
    """``numba.njit(**options)``, compiled on first use (numba is imported then, not at import)."""
    return lambda f: LazyJit(f, options)


def materialize(target: Any = None) -> Any:
    """Import numba, make every :class:`LazyJit` its dispatcher, and put the dispatchers where modules
    (module globals) and classes (``kernel = staticmethod(…)``) held the lazy functions; returns
    ``target``'s dispatcher (``target`` itself if it is not lazy)."""
    pending = [lz for lz in LazyJit._all if lz.dispatcher is None]
    if pending:
        import numba
        from numba.extending import typeof_impl

        if not getattr(LazyJit, "_typed", False):  # a reference not replaced below still types as its dispatcher
            typeof_impl.register(LazyJit)(lambda val, c: typeof_impl(materialize(val), c))
            LazyJit._typed = True
        for lz in pending:
            lz.dispatcher = numba.njit(**lz.options)(lz.py_func)
        for mod in list(sys.modules.values()):
            d = getattr(mod, "__dict__", None)
            if not isinstance(d, dict):
                continue
            for k, v in list(d.items()):
                if type(v) is LazyJit:
                    d[k] = v.dispatcher
                elif isinstance(v, type):
                    sm = v.__dict__.get("kernel")
                    if isinstance(sm, staticmethod) and type(sm.__func__) is LazyJit:
                        setattr(v, "kernel", staticmethod(sm.__func__.dispatcher))
    return target.dispatcher if type(target) is LazyJit else target


@njit(**JIT)
def sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(**JIT)
def psi_ratio(x: float, eps: float) -> float:
    """ψε(x)/x for x >= 0, π/(2ε) at 0."""
    if x <= eps:
        if x == 0.0:
            return math.pi / (2.0 * eps)
        return math.sin(math.pi * x / (2.0 * eps)) / x
    return 1.0 / x


@njit(**JIT)
def inv_norm_spd(M):
    """‖M⁻¹‖₂ = 1/λmin for a symmetric positive-definite M (upper triangle read)."""
    n = M.shape[0]
    S = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            S[i, j] = M[i, j]
            S[j, i] = M[i, j]
    return 1.0 / np.linalg.eigvalsh(S)[0]


@njit(**JIT)
def symmetric_from_upper(M, out):
    """``out`` = the symmetric matrix whose upper triangle is ``M``'s."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i, n):
            out[i, j] = M[i, j]
            out[j, i] = M[i, j]


__all__ = ["JIT", "LazyJit", "inv_norm_spd", "materialize", "njit", "psi_ratio", "sign", "symmetric_from_upper"]
