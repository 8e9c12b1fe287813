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


def stack_empty(n: int) -> np.ndarray:
    """``np.empty(n)`` of float64; in a compiled kernel, on the kernel's stack (no heap allocation,
    58 ns a call saved): scratch that must not be returned or kept, as it lives until the kernel returns."""
    return np.empty(n)


def _register_stack_empty() -> None:
    """numba's form of :func:`stack_empty`: an intrinsic that allocas the data, inlined into the caller's
    own IR (``inline="always"``) so that the memory is the calling kernel's frame."""
    from numba import types
    from numba.extending import intrinsic, overload
    from numba.np.arrayobj import make_array, populate_array

    @intrinsic
    def _alloca_array(typingctx, n):
        arrty = types.Array(types.float64, 1, "C")

        def codegen(context, builder, signature, args):
            data = builder.alloca(context.get_value_type(types.float64), size=args[0])
            ary = make_array(arrty)(context, builder)
            itemsize = context.get_constant(types.intp, 8)
            populate_array(ary, data=data, shape=[args[0]], strides=[itemsize], itemsize=itemsize, meminfo=None)
            return ary._getvalue()

        return arrty(types.intp), codegen

    @overload(stack_empty, inline="always")
    def _stack_empty(n):
        def impl(n):
            return _alloca_array(n)

        return impl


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
            _register_stack_empty()
            LazyJit._typed = True  # type: ignore[attr-defined]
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


@njit(**JIT, inline="always")  # numba's own inlining: each kernel is its own LLVM module, not inlined across
def sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(**JIT, inline="always")
def psi_ratio(x: float, eps: float) -> float:
    """ψε(x)/x for x >= 0, π/(2ε) at 0."""
    if x <= eps:
        if x == 0.0:
            return math.pi / (2.0 * eps)
        return math.sin(math.pi * x / (2.0 * eps)) / x
    return 1.0 / x


@njit(**JIT, inline="always")
def _min_eig_jacobi(A, n):
    """The smallest eigenvalue of the symmetric matrix in ``A[:n*n]`` (row-major, both triangles; destroyed),
    by cyclic Jacobi rotations (Rutishauser's formulas) until the off-diagonal part is below one rounding of
    the diagonal. No heap allocation and no LAPACK, so that a kernel using it can be exported as native code
    (``ftsmc export``); agrees with LAPACK's ``eigvalsh`` to a few roundings (``tests/test_functions.py``)."""
    for _sweep in range(64):
        off = 0.0
        diag = 0.0
        for i in range(n):
            diag += A[i * n + i] * A[i * n + i]
            for j in range(i + 1, n):
                off += A[i * n + j] * A[i * n + j]
        if off <= 1e-34 * diag or off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p * n + q]
                if apq == 0.0:
                    continue
                theta = (A[q * n + q] - A[p * n + p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                tau = s / (1.0 + c)
                A[p * n + p] -= t * apq
                A[q * n + q] += t * apq
                A[p * n + q] = 0.0
                A[q * n + p] = 0.0
                for k in range(n):
                    if k != p and k != q:
                        akp = A[k * n + p]
                        akq = A[k * n + q]
                        A[k * n + p] = akp - s * (akq + tau * akp)
                        A[p * n + k] = A[k * n + p]
                        A[k * n + q] = akq + s * (akp - tau * akq)
                        A[q * n + k] = A[k * n + q]
    lo = A[0]
    for i in range(1, n):
        lo = min(lo, A[i * n + i])
    return lo


@njit(**JIT)
def inv_norm_spd(M):
    """‖M⁻¹‖₂ = 1/λmin for a symmetric positive-definite M (upper triangle read)."""
    n = M.shape[0]
    A = stack_empty(n * n)
    for i in range(n):
        for j in range(i, n):
            A[i * n + j] = M[i, j]
            A[j * n + i] = M[i, j]
    return 1.0 / _min_eig_jacobi(A, n)


@njit(**JIT)
def inv_norm_spd_flat(m, n):
    """:func:`inv_norm_spd` of the n×n matrix given row-major in ``m[:n*n]`` (a law's ``"M"`` term)."""
    A = stack_empty(n * n)
    for i in range(n):
        for j in range(i, n):
            A[i * n + j] = m[i * n + j]
            A[j * n + i] = m[i * n + j]
    return 1.0 / _min_eig_jacobi(A, n)


@njit(**JIT, inline="always")
def solve_spd(m, n, b, L, x):
    """``x = M⁻¹ b`` for a symmetric positive-definite ``M`` given row-major in ``m[:n*n]``, by Cholesky
    (``L``: n·n scratch); returns False (x untouched) if ``M`` is not positive definite."""
    for j in range(n):
        d = m[j * n + j]
        for k in range(j):
            d -= L[j * n + k] * L[j * n + k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        L[j * n + j] = d
        for i in range(j + 1, n):
            v = m[i * n + j]
            for k in range(j):
                v -= L[i * n + k] * L[j * n + k]
            L[i * n + j] = v / d
    for i in range(n):  # L z = b
        v = b[i]
        for k in range(i):
            v -= L[i * n + k] * x[k]
        x[i] = v / L[i * n + i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = z
        v = x[i]
        for k in range(i + 1, n):
            v -= L[k * n + i] * x[k]
        x[i] = v / L[i * n + i]
    return True


@njit(**JIT)
def symmetric_from_upper(M, out):
    """``out`` = the symmetric matrix whose upper triangle is ``M``'s."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i, n):
            out[i, j] = M[i, j]
            out[j, i] = M[i, j]


__all__ = [
    "JIT",
    "LazyJit",
    "inv_norm_spd",
    "inv_norm_spd_flat",
    "materialize",
    "njit",
    "psi_ratio",
    "sign",
    "solve_spd",
    "stack_empty",
    "symmetric_from_upper",
]
