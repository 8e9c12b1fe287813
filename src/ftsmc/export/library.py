"""An exported law back in ftsmc: :class:`ExportedLaw` loads the library ``ftsmc export`` wrote (ctypes, its C
ABI ``ftsmc_law.h``) and is a controller wherever one is taken: :func:`ftsmc.simulate`, batches and sweeps run
the exported code itself (a law with states, called back from the closed loop), so that what ships is what
was simulated and compared."""

from __future__ import annotations

import ctypes
import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate as _v
from ..errors import ParameterError, ShapeError
from .native import ExportError

#: the ABI this ftsmc reads (FTSMC_LAW_ABI_VERSION of ftsmc_law.h)
ABI_VERSION = 1
LIBRARY = "lib/libftsmc_law.so"
_f64p = ctypes.POINTER(ctypes.c_double)
FLAGS = {1: "torque_clipped", 2: "rate_limited", 4: "state_held", 8: "safe_torque"}


def _private_copy(lib_path: Path, digest: str) -> Path:
    """The library at a path named by its content (its SHA-256), beside links to what it bundles: the dynamic
    loader keeps one library per path, so a folder exported again in this process would otherwise hand back the
    library it loaded first."""
    import os
    import shutil
    import tempfile

    from .._io import cache_dir

    root = cache_dir("exported") or Path(tempfile.gettempdir()) / f"ftsmc-exported-{os.getuid()}"
    folder = root / digest[:32]
    target = folder / lib_path.name
    if target.is_file():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    for dep in lib_path.parent.glob("*.so*"):  # the libraries it bundles, found through its $ORIGIN
        if dep.name != lib_path.name and not (folder / dep.name).exists():
            try:
                (folder / dep.name).symlink_to(dep.resolve())
            except FileExistsError:
                pass
    tmp = folder / f".{lib_path.name}.{os.getpid()}.tmp"
    shutil.copyfile(lib_path, tmp)
    os.replace(tmp, target)
    return target


def _described(lib: Any, manifest: dict[str, Any], where: Path) -> dict[str, Any]:
    """The library's description of itself (``ftsmc_law_describe``), and the manifest checked against it: a
    manifest that says another law, other gains, another state count or another arm is refused, naming the key."""
    try:
        told = json.loads(lib.ftsmc_law_describe().decode())
    except (ValueError, UnicodeDecodeError, AttributeError) as exc:
        raise ExportError(f"the library beside {where} does not describe itself ({exc}): export again") from None
    for section, keys in (("law", ("kind", "params", "n_states")), ("arm", ("name", "nv", "joints", "model_sha256"))):
        for key in keys:
            said = (manifest.get(section) or {}).get(key)
            if said != told[section][key]:
                raise ExportError(
                    f"{where} says {section}.{key} = {said!r}, but its library says {told[section][key]!r}: the "
                    "manifest was edited or belongs to another export; export again"
                )
    return told


def _ptr(a: np.ndarray) -> Any:
    return a.ctypes.data_as(_f64p)


class ExportedLaw:
    """The law of an export folder ``path`` (``ftsmc export --out path``), through its shared library.

    **An export folder is trusted code**: loading it loads its shared library, native code that runs in this
    process with your rights (as a plug-in does); load only exports you made or trust.

    Args:
        path: the export folder (holding ``manifest.json``, ``model.txt`` and ``lib/libftsmc_law.so``).

    Attributes:
        kind, nv, n_states, manifest (the export's ``manifest.json``), params (its gains by name).

    As a controller it is a law with states (``n_states``, :meth:`initial_state`, ``law(t, q, dq, ref, x) ->
    (tau, dx)``); :meth:`step` is :meth:`ftsmc.Controller.step`'s call and result (``[τ, s, ẋ_c]``), and
    :meth:`control` the library's fixed-rate step with its states held inside and the safety layer on.
    """

    def __init__(self, path: str | Path) -> None:
        import os

        if not isinstance(path, (str, os.PathLike)) or not str(path):
            raise _v.ParameterTypeError("path", "an export folder (a path, as ftsmc export --out wrote it)", path)
        self.path = Path(path).resolve()
        manifest = self.path / "manifest.json"
        if not manifest.is_file():
            raise ExportError(
                f"{self.path} is not an export folder of ftsmc (no manifest.json): ftsmc export --out DIR"
            )
        try:
            self.manifest = json.loads(manifest.read_text())
        except (OSError, ValueError) as exc:
            raise ExportError(f"{manifest}: unreadable ({exc})") from None
        if not isinstance(self.manifest, dict) or not isinstance(self.manifest.get("law"), dict):
            raise ExportError(f"{manifest}: not an export's manifest (no law table)")
        lib_path = self.path / LIBRARY
        try:
            data = lib_path.read_bytes()
        except OSError as exc:
            raise ExportError(f"{lib_path} cannot be read: {exc.strerror or exc}") from None
        digest = hashlib.sha256(data).hexdigest()
        want = self.manifest.get("library_sha256")
        if want is not None and want != digest:  # cut or replaced: never handed to dlopen (a cut ELF dies in it)
            raise ExportError(
                f"{lib_path} is not the library its manifest describes (SHA-256 {digest[:16]}…, the manifest's "
                f"{str(want)[:16]}…): cut, replaced or edited; export again"
            )
        if data[:4] != b"\x7fELF":
            raise ExportError(f"{lib_path} is not a shared library (no ELF header)")
        try:  # under a path of its own content: a re-export in one folder is never the library loaded before
            lib = ctypes.CDLL(str(_private_copy(lib_path, digest)))
        except OSError as exc:
            raise ExportError(f"{lib_path} cannot be loaded: {exc}") from None
        self._lib = lib
        if lib.ftsmc_law_abi_version() != ABI_VERSION:
            raise ExportError(
                f"{lib_path} has C ABI {lib.ftsmc_law_abi_version()}; this ftsmc reads ABI {ABI_VERSION}: export again"
            )
        lib.ftsmc_law_create.argtypes = [ctypes.c_char_p, ctypes.POINTER(ctypes.c_void_p)]
        lib.ftsmc_law_destroy.argtypes = [ctypes.c_void_p]
        lib.ftsmc_law_destroy.restype = None
        lib.ftsmc_law_eval.argtypes = [ctypes.c_void_p, ctypes.c_double, _f64p, _f64p, _f64p]
        six: list[Any] = [_f64p] * 6
        lib.ftsmc_law_step.argtypes = [ctypes.c_void_p, ctypes.c_double, *six]
        lib.ftsmc_law_initial_state.argtypes = [ctypes.c_void_p, ctypes.c_double, *six]
        lib.ftsmc_law_flags.argtypes = [ctypes.c_void_p]
        lib.ftsmc_law_reset.argtypes = [ctypes.c_void_p]
        lib.ftsmc_law_get_state.argtypes = [ctypes.c_void_p, _f64p, _f64p]
        lib.ftsmc_law_set_state.argtypes = [ctypes.c_void_p, _f64p]
        lib.ftsmc_law_set_param.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_double]
        lib.ftsmc_law_set_rate_limit.argtypes = [ctypes.c_void_p, ctypes.c_double]
        lib.ftsmc_law_status_string.restype = ctypes.c_char_p
        lib.ftsmc_law_describe.restype = ctypes.c_char_p
        handle: Any = ctypes.c_void_p()
        status = lib.ftsmc_law_create(str(self.path / "model.txt").encode(), ctypes.byref(handle))
        if status != 0:
            raise ExportError(f"{self.path}: ftsmc_law_create: {self._status(status)}")
        self._h = handle
        told = _described(lib, self.manifest, manifest)  # the library's own word, the manifest checked against it
        law = self.manifest["law"]
        self.kind = told["law"]["kind"]
        self.name = law.get("label", self.kind)
        self.label = f"{self.name} (exported)"
        self.nv = int(told["arm"]["nv"])
        self.n_states = int(told["law"]["n_states"])
        self.params = dict(told["law"]["params"])
        self._names = list(law.get("state_names", [f"x{i}" for i in range(self.n_states)]))
        n, ny = self.nv, 2 * self.nv + self.n_states
        self._out = np.empty(ny)
        self._y = np.empty(ny)
        self._tau = np.empty(n)

    def _status(self, status: int) -> str:
        return f"status {status}, {self._lib.ftsmc_law_status_string(status).decode()}"

    def __reduce__(self) -> Any:  # to a worker process: the folder, loaded there
        return (ExportedLaw, (str(self.path),))

    def __del__(self) -> None:
        h = self.__dict__.get("_h")
        if h is not None and h.value:
            self._lib.ftsmc_law_destroy(h)
            self._h = None

    def __repr__(self) -> str:
        return f"ExportedLaw({str(self.path)!r}, kind={self.kind!r})"

    # -- the law ---------------------------------------------------------------
    def step(self, t: float, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """:meth:`ftsmc.Controller.step` through the library (``ftsmc_law_eval``): ``[τ, s, ẋ_c]`` at ``y =
        [q, q̇, x_c]``, ``r = [q_d; q̇_d; q̈_d]`` (float64, C-contiguous), into an array the next call overwrites."""
        n, ny = self.nv, self._out.size
        if not (
            isinstance(y, np.ndarray) and isinstance(r, np.ndarray) and y.dtype == np.float64 and r.dtype == np.float64
            and y.shape == (ny,) and r.shape == (3, n) and y.flags.c_contiguous and r.flags.c_contiguous
        ):  # fmt: skip
            raise ShapeError(
                "y, r",
                f"float64 C-contiguous arrays of shapes {(ny,)} and {(3, n)}",
                f"{getattr(y, 'shape', type(y).__name__)} and {getattr(r, 'shape', type(r).__name__)}",
                "",
            )
        status = self._lib.ftsmc_law_eval(self._h, float(t), _ptr(y), _ptr(r), _ptr(self._out))
        if status != 0:
            raise ExportError(f"the exported {self.kind} failed at t = {t:.6g} s: {self._status(status)}")
        return self._out

    def __call__(self, t: float, q: np.ndarray, dq: np.ndarray, ref: Any, x: np.ndarray | None = None) -> Any:
        """The law as :func:`ftsmc.simulate` calls a Python law: ``(τ, ẋ_c)`` with states given, or ``τ`` for a
        law without states (``n_states = 0``)."""
        n = self.nv
        y = self._y
        y[:n], y[n : 2 * n] = q, dq
        if self.n_states:
            y[2 * n :] = x
        out = self.step(t, y, np.ascontiguousarray(np.stack(ref), dtype=float))
        if not self.n_states:
            return out[:n].copy()
        return out[:n].copy(), out[2 * n :].copy()

    def initial_state(self, t0: float, q0: np.ndarray, dq0: np.ndarray, ref0: Any) -> np.ndarray:
        """``x_c(t0)`` as the library starts it (``ftsmc_law_initial_state``)."""
        n = self.nv
        arrs = [np.ascontiguousarray(a, dtype=float).reshape(n) for a in (q0, dq0, *ref0)]
        x = np.empty(max(self.n_states, 1))
        status = self._lib.ftsmc_law_initial_state(self._h, float(t0), *map(_ptr, arrs), _ptr(x))
        if status != 0:
            raise ExportError(f"the exported {self.kind}: ftsmc_law_initial_state: {self._status(status)}")
        return x[: self.n_states].copy()

    def state_names(self) -> list[str]:
        return list(self._names)

    # -- the library's fixed-rate step -----------------------------------------
    def control(self, t: float, q: Any, dq: Any, qd: Any, dqd: Any, ddqd: Any) -> tuple[np.ndarray, int, list[str]]:
        """The library's ``ftsmc_law_step``: ``(τ to apply, status, what the safety layer did)``; its states
        live in the library (:meth:`state`, :meth:`reset`)."""
        n = self.nv
        if isinstance(t, bool) or not isinstance(t, (int, float, np.floating, np.integer)):
            raise _v.ParameterTypeError("t", "a time [s] (a number)", t)
        arrs = []
        for nm, a in zip(("q", "dq", "qd", "dqd", "ddqd"), (q, dq, qd, dqd, ddqd)):
            try:
                arr = np.ascontiguousarray(a, dtype=float)
            except (TypeError, ValueError):
                raise _v.ParameterTypeError(nm, f"{n} real numbers", a) from None
            if arr.shape != (n,):  # values as given: a non-finite one is the library's to answer (status 4)
                raise ShapeError(nm, n, arr.shape, "values")
            arrs.append(arr)
        status = self._lib.ftsmc_law_step(self._h, float(t), *map(_ptr, arrs), _ptr(self._tau))
        flags = self._lib.ftsmc_law_flags(self._h)
        return self._tau.copy(), int(status), [name for bit, name in FLAGS.items() if flags & bit]

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x_c, s)`` of the library's last :meth:`control` step."""
        x, s = np.empty(max(self.n_states, 1)), np.empty(self.nv)
        self._lib.ftsmc_law_get_state(self._h, _ptr(x), _ptr(s))
        return x[: self.n_states].copy(), s

    def set_state(self, x: Any) -> None:
        """Set the library's controller states (each within the law's bounds): the next :meth:`control`
        evaluates the law at them."""
        x = np.ascontiguousarray(_v.vector("x", x, self.n_states, "controller states"), dtype=float)
        if self._lib.ftsmc_law_set_state(self._h, _ptr(x if x.size else np.zeros(1))) != 0:
            lo_hi = self.manifest["law"]["state_bounds"]
            raise ParameterError("x", f"lie within the law's state bounds {lo_hi}", x.tolist())

    def reset(self) -> None:
        self._lib.ftsmc_law_reset(self._h)

    def set_rate_limit(self, rate: float) -> None:
        """The safety layer's torque-rate limit [N·m/s] (0: none)."""
        rate = _v.real("rate", rate)
        if not (rate >= 0.0 and math.isfinite(rate)):
            raise ParameterError("rate", "be a finite torque rate >= 0 [N·m/s] (0: no limit)", rate)
        self._lib.ftsmc_law_set_rate_limit(self._h, rate)

    def set_param(self, name: str, value: float) -> None:
        """Set a gain in the library (one the manifest lists as settable, within its range)."""
        settable = self.manifest["law"].get("settable", [])
        if name not in settable:
            raise ParameterError(
                "name", f"be a parameter that can be set after export ({', '.join(settable) or 'none'})", name
            )
        status = self._lib.ftsmc_law_set_param(self._h, name.encode(), _v.real(name, value))
        if status != 0:
            lo, hi = self.manifest["law"]["ranges"][name]
            raise ParameterError(name, f"lie within its range [{lo:g}, {hi:g}] (ends as the law declares)", value)
        self.params[name] = float(value)


__all__ = ["ABI_VERSION", "ExportedLaw"]
