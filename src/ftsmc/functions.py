r"""Elementwise building blocks of the paper's laws.

All functions work elementwise on scalars or arrays and never raise a negative
number to a fractional power: exponents are always applied to ``|x|``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import _validate as _v


def sig(x: ArrayLike, a: ArrayLike) -> np.ndarray:
    r"""Signed power.

    .. math:: \mathrm{sig}(x)^a = |x|^a \operatorname{sign}(x)

    Args:
        x: argument, any shape.
        a: exponent, broadcastable to ``x``; must be > 0 wherever ``x`` can be 0.
    """
    x = np.asarray(x, dtype=float)
    return np.abs(x) ** a * np.sign(x)


def psi_eps(x: ArrayLike, eps: float) -> np.ndarray:
    r"""The saturation ψε of (26), for ``x >= 0``.

    .. math:: \psi_\varepsilon(x) = \begin{cases}\sin\frac{\pi x}{2\varepsilon} & x \le \varepsilon\\
              1 & x > \varepsilon\end{cases}
    """
    x = _nonneg("x", x)
    eps = check_eps(eps)
    return np.where(x <= eps, np.sin(np.pi * np.minimum(x, eps) / (2.0 * eps)), 1.0)


def psi_ratio(x: ArrayLike, eps: float) -> np.ndarray:
    r"""The bounded ratio ψε(x)/x, for ``x >= 0``; equals π/(2ε) at ``x = 0``.

    .. math:: \frac{\psi_\varepsilon(x)}{x} = \frac{\pi}{2\varepsilon}\,
              \mathrm{sinc}\!\left(\frac{x}{2\varepsilon}\right) \; (x \le \varepsilon),
              \qquad \frac{1}{x} \; (x > \varepsilon)

    It never exceeds π/(2ε), so the control law stays bounded as ϖ → 0.
    """
    x = _nonneg("x", x)
    eps = check_eps(eps)
    inside = x <= eps
    safe = np.where(inside, eps, x)  # avoids 1/0 in the branch that is not taken
    return np.where(inside, (np.pi / (2.0 * eps)) * np.sinc(np.minimum(x, eps) / (2.0 * eps)), 1.0 / safe)


def gamma_exponent(z: ArrayLike, r: float) -> np.ndarray:
    """Piecewise exponent ``γ(z) = r`` if ``|z| > 1`` else ``1``."""
    return np.where(np.abs(np.asarray(z, dtype=float)) > 1.0, r, 1.0)


def eta_exponent(z: ArrayLike, r: float, phi: float) -> np.ndarray:
    """Piecewise exponent ``η(z) = r`` if ``|z| > 1`` else ``φ``."""
    return np.where(np.abs(np.asarray(z, dtype=float)) > 1.0, r, phi)


def lemma3_rhs(z: ArrayLike, alpha: float, c: float, r: float, phi: float) -> np.ndarray:
    r"""Right-hand side of the fast fixed-time system (9).

    .. math:: \dot z = -\alpha\,\mathrm{sig}(z)^{\gamma} - c\,\mathrm{sig}(z)^{\eta}
    """
    z = np.asarray(z, dtype=float)
    return -alpha * sig(z, gamma_exponent(z, r)) - c * sig(z, eta_exponent(z, r, phi))


def _nonneg(name: str, x: ArrayLike) -> np.ndarray:
    try:
        if isinstance(x, (str, bytes)) or np.iscomplexobj(x):
            raise TypeError
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise _v.ParameterTypeError(name, "real numbers", x) from None
    if not np.all(x >= 0.0):  # also catches nan
        raise _v.ParameterError(
            name,
            "contain only finite numbers >= 0 (ψε is defined on [0, ∞))",
            x.tolist() if x.size <= 8 else f"array with min {np.nanmin(x)}",
        )
    return x


def check_eps(eps: float) -> float:
    """Validate ``0 < ε < 1`` (and ε ≥ 1e-9, so that π/(2ε) stays finite)."""
    v = _v.open_interval("eps", eps, 0.0, 1.0)
    if v < 1e-9:
        raise _v.ParameterError("eps", "be >= 1e-09 so that pi/(2 eps) stays finite", eps)
    return v


__all__ = ["eta_exponent", "gamma_exponent", "lemma3_rhs", "psi_eps", "psi_ratio", "sig"]
