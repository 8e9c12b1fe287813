r"""A law and its gains as a small C library that runs without Python: ``ftsmc export``.

:func:`export` turns a compiled law (built-in or a plug-in's), its parameters (a tune's ``best.toml`` or
given) and the arm's nominal model into an export folder::

    DIR/include/ftsmc_law.h        the C ABI, documented in the header itself
    DIR/lib/libftsmc_law.so        the law's kernel (its numba code, as native code), the nominal terms
                                   through Pinocchio's C++ API, the states and the safety layer
    DIR/lib/cmake/ftsmc_law/       find_package(ftsmc_law) (target ftsmc_law::ftsmc_law)
    DIR/model.txt                  the nominal model (Pinocchio's text serialization), checked at create
    DIR/example/example.c          a fixed-rate loop calling the law, timing each call (and its CMakeLists.txt)
    DIR/manifest.json              the law, its gains, the arm and its model hash, ftsmc's version, the
                                   target, and the checks the export ran with their figures

The kernel is never written twice: the library is linked from the object file of the kernel's own LLVM IR
(:mod:`ftsmc.export.native`), the runtime (``src/cpp/export/runtime.cpp``, built with ftsmc) and a
generated table of the law's numbers. Before the folder is written the library is loaded back and checked
against :meth:`ftsmc.Controller.step` on random states (``checks`` in the manifest); a law that cannot run
without Python (a plain callable, a kernel that allocates) is refused with the reason.

Plug-ins named here are trusted code: exporting one imports it (and runs it), in this process and in the
child that compiles its kernel.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import types
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .. import _compiled, _io
from .. import _validate as _v
from .._version import __version__
from ..controllers import REGISTRY, Controller
from ..controllers.plugins import load_plugin, plugin_path
from ..errors import FtsmcError, ParameterError, PluginError, UnknownNameError
from ..robots import Robot, load_robot
from ..tomlfiles import load_params_file
from .library import ABI_VERSION, LIBRARY, ExportedLaw
from .native import TARGETS, ExportError, kernel_object

HERE = Path(__file__).resolve().parent
#: how many random states the export checks the library on against Controller.step
CHECK_STATES = 1000


def _installed(what: str, name: str, fallback: Path, built: str) -> Path:
    """``export/<name>`` beside the compiled loop (where ftsmc's install puts what CMake built or copied), else
    ``fallback`` (a source tree's), naming ``what`` is missing and how it is ``built`` otherwise."""
    loop = Path(_compiled.module().__file__).resolve().parent
    for candidate in (loop / "export" / name, fallback):
        if candidate.exists():
            return candidate
    raise ExportError(
        f"{what} is not installed beside {loop}: reinstall ftsmc (`pip install -e .` {built} with the compiled loop)"
    )


def _c_side() -> Path:
    """The folder of the export's C side (``ftsmc_law.h``, ``law_config.h``, the C example, its CMake files):
    installed with the compiled loop (``ftsmc/export/c``), or ``src/cpp/export`` of a source tree."""
    return _installed("the export's C side (ftsmc_law.h and its files)", "c", HERE.parents[1] / "cpp" / "export",
                      "installs it")  # fmt: skip


def _runtime_archive() -> Path:
    """The runtime static library built with ftsmc (beside the compiled loop, in the installed package)."""
    return _installed("the export runtime (libftsmc_law_runtime.a)", "libftsmc_law_runtime.a",
                      HERE / "libftsmc_law_runtime.a", "builds it")  # fmt: skip


def _pinocchio_lib() -> Path:
    import pinocchio

    prefix = Path(pinocchio.__file__).resolve().parents[4]  # cmeel.prefix/lib/python3.X/site-packages/pinocchio
    lib = prefix / "lib"
    if not (lib / "libpinocchio_default.so").exists():
        raise ExportError(f"libpinocchio_default.so not found in {lib} (the pin wheel's cmeel.prefix)")
    return lib


def fnv1a(text: str) -> int:
    """FNV-1a 64 of ``text``'s UTF-8 bytes: the model hash the library checks at create."""
    h = 1469598103934665603
    for b in text.encode():
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


# ----------------------------------------------------------------------------- what the library holds
def _initial_state_table(ctrl: Controller) -> np.ndarray:
    """The law's ``initial_state(t0, q0, dq0, (qd0, dqd0, ddqd0))`` as an affine map of the start ``z = (t0,
    q0, dq0, qd0, dqd0, ddqd0)``: rows ``[c, A]`` (n_states × (1 + 1 + 5 nv)), found by unit probes and checked
    at random starts; a law whose start is not affine in them cannot be started by the library."""
    n, ns = ctrl.nv, ctrl.n_states
    width = 1 + 5 * n

    def f(z: np.ndarray) -> np.ndarray:
        parts = [z[1 + k * n : 1 + (k + 1) * n] for k in range(5)]
        x = ctrl.initial_state(float(z[0]), parts[0], parts[1], (parts[2], parts[3], parts[4]))
        return np.asarray(x, dtype=float).reshape(ns)

    c = f(np.zeros(width))
    A = np.empty((ns, width))
    for j in range(width):
        e = np.zeros(width)
        e[j] = 1.0
        A[:, j] = f(e) - c
    rng = np.random.default_rng(0)
    for _ in range(4):
        z = rng.uniform(-2.0, 2.0, width)
        x = f(z)
        if not np.allclose(x, c + A @ z, rtol=1e-12, atol=1e-12):
            raise ExportError(
                f"the law {ctrl.kind!r} cannot be exported: its initial_state is not affine in the start (t0, q0, "
                "dq0, reference), so the library could not start its states as ftsmc does"
            )
    return np.column_stack([c, A]) if ns else np.zeros((0, 1 + width))


def _c_double(x: float) -> str:
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    if math.isnan(x):
        raise ExportError("a value of the law is not a number (nan): nothing to export")
    return float(x).hex()


def _c_array(ctype: str, name: str, values: Sequence[Any], fmt: Any) -> str:
    body = ", ".join(fmt(v) for v in values) if len(values) else "0"
    return f"static const {ctype} {name}[] = {{{body}}};\n"


def _c_string(text: str) -> str:
    """A C string literal of ``text`` (escaped byte by byte: any text, no trigraphs or line splits)."""
    out = []
    for b in text.encode():
        out.append(f"\\{b:03o}" if (b < 32 or b > 126 or b in (34, 92, 63)) else chr(b))
    return '"' + "".join(out) + '"'


def _config_source(cfg: dict[str, Any]) -> str:
    d, i = _c_double, str
    src = [
        "/* generated by ftsmc export: the law's numbers (do not edit) */",
        "#include <math.h>",
        '#include "law_config.h"',
        "",
    ]
    src.append(_c_array("int64_t", "terms", cfg["terms"], i))
    src.append(_c_array("double", "p", cfg["p"], d))
    src.append("static const char* const names[] = {" + ", ".join(_c_string(n) for n in cfg["names"]) + "};\n")
    for key in ("settable", "lo_open", "hi_open"):
        src.append(_c_array("int64_t", key, cfg[key], i))
    for key in ("lo", "hi", "effort", "x_lo", "x_hi", "x0"):
        src.append(_c_array("double", key, cfg[key], d))
    src.append(_c_array("int64_t", "vidx", cfg["vidx"], i))
    src.append(_c_array("int64_t", "qidx", cfg["qidx"], i))
    src.append(_c_array("uint8_t", "cont", cfg["cont"], i))
    fields = [
        ("describe", _c_string(cfg["describe"])),
        ("kind", _c_string(cfg["kind"])),
        ("nv", i(cfg["nv"])),
        ("nq", i(cfg["nq"])),
        ("n_states", i(cfg["n_states"])),
        ("np", i(len(cfg["p"]))),
        ("n_fields", i(len(cfg["names"]))),
        ("accel", i(cfg["accel"])),
        ("n_terms", i(len(cfg["terms"]))),
        ("terms", "terms"),
        ("p", "p"),
        ("names", "names"),
        ("settable", "settable"),
        ("lo", "lo"),
        ("hi", "hi"),
        ("lo_open", "lo_open"),
        ("hi_open", "hi_open"),
        ("effort", "effort"),
        ("x_lo", "x_lo"),
        ("x_hi", "x_hi"),
        ("x0", "x0"),
        ("vidx", "vidx"),
        ("qidx", "qidx"),
        ("cont", "cont"),
        ("model_hash", f"{cfg['model_hash']}ULL"),
        ("model_text", _c_string(cfg["model_text"])),
        ("period", d(cfg["period"])),
        ("rate_limit", d(cfg["rate_limit"])),
    ]
    src.append(
        "const struct ftsmc_law_config ftsmc_law_cfg = {\n" + ",\n".join(f"  .{k} = {v}" for k, v in fields) + "\n};\n"
    )
    return "\n".join(src)


# ----------------------------------------------------------------------------- the toolchain
def _run(cmd: list[str], what: str) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        msg = (proc.stderr or proc.stdout).strip().splitlines()
        raise ExportError(f"{what} failed ({cmd[0]}): " + " | ".join(msg[-4:]))


def _compiler(env: str, names: Sequence[str]) -> str:
    for name in [os.environ.get(env, "")] + list(names):
        if name and shutil.which(name):
            return name
    raise ExportError(f"no C/C++ compiler found (tried ${env}, {', '.join(names)}): ftsmc export links the library")


def _link(stage: Path, work: Path, kernel_o: Path, config_c: Path) -> Path:
    cc = _compiler("CC", ("cc", "gcc", "clang"))
    cxx = _compiler("CXX", ("c++", "g++", "clang++"))
    config_o = work / "law_config.o"
    _run(
        [cc, "-std=c11", "-O2", "-fPIC", "-c", str(config_c), "-I", str(_c_side()), "-o", str(config_o)],
        "compiling the law's table",
    )
    script = work / "exports.map"
    api = sorted(set(re.findall(r"\b(ftsmc_law_[a-z_]+)\(", (_c_side() / "ftsmc_law.h").read_text())))
    script.write_text("{ global: " + " ".join(f"{name};" for name in api) + " local: *; };\n")  # the header's API only
    lib_dir = stage / "lib"
    lib_dir.mkdir(parents=True, exist_ok=True)
    out = stage / LIBRARY
    pin_lib = _pinocchio_lib()
    _run(
        [
            cxx, "-shared", "-o", str(out), str(kernel_o), str(config_o),
            "-Wl,--whole-archive", str(_runtime_archive()), "-Wl,--no-whole-archive",
            f"-L{pin_lib}", "-lpinocchio_default", "-lboost_serialization", "-lm",
            "-Wl,-rpath,$ORIGIN", "-Wl,-soname,libftsmc_law.so", f"-Wl,--version-script={script}",
            "-Wl,--no-undefined",
        ],
        "linking the law's library",
    )  # fmt: skip
    _bundle(out, lib_dir, pin_lib)
    return out


#: where a system's own libraries live: what an export does not bundle (the C and C++ runtimes)
SYSTEM_LIB_DIRS = ("/lib/", "/lib64/", "/usr/lib/", "/usr/lib64/", "/usr/local/lib/")


def _bundle(library: Path, lib_dir: Path, pin_lib: Path) -> list[str]:
    """Copy beside ``library`` every shared library it loads from outside the system's folders (Pinocchio's and
    Boost's from the pin wheel), so that the export is a folder one can copy (its RUNPATH is ``$ORIGIN``); their
    licences in ``lib/THIRD_PARTY.txt``. Returns the names bundled."""
    import importlib.metadata

    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    env["LD_LIBRARY_PATH"] = str(pin_lib)  # resolve as the link did (the RUNPATH is $ORIGIN from now on)
    try:
        text = subprocess.run(["ldd", str(library)], capture_output=True, text=True, check=True, env=env).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise ExportError(f"cannot list what the law's library loads (ldd: {exc}); nothing written") from None
    bundled = []
    for line in text.splitlines():
        m = re.match(r"\s*(\S+)\s+=>\s+(/\S+)", line)
        if not m or m.group(2).startswith(SYSTEM_LIB_DIRS) or Path(m.group(2)).resolve() == library.resolve():
            continue
        if "not found" in line:
            raise ExportError(f"the law's library needs {m.group(1)}, which is not found; nothing written")
        shutil.copy2(Path(m.group(2)).resolve(), lib_dir / m.group(1))
        bundled.append(m.group(1))
    notes = ["Shared libraries bundled beside libftsmc_law.so (its RUNPATH is $ORIGIN), and their licences:", ""]
    licences = {
        "pinocchio": ("libpinocchio", "BSD-2-Clause"),
        "boost": ("cmeel-boost", "BSL-1.0 (Boost Software License 1.0)"),
    }
    for name in bundled:
        key = next((k for k in licences if k in name), None)
        if key is None:
            notes.append(f"- {name}")
            continue
        dist, spdx = licences[key]
        notes.append(f"- {name}: {spdx}")
        try:
            files = importlib.metadata.distribution(dist).files or []
            text = next((str(f.read_text()) for f in files if "LICENSE" in f.name.upper()), "")
        except importlib.metadata.PackageNotFoundError:
            text = ""
        if text:
            notes += ["", text.strip(), ""]
    (lib_dir / "THIRD_PARTY.txt").write_text("\n".join(notes) + "\n")
    return bundled


# ----------------------------------------------------------------------------- the checks
def _random_inputs(ctrl: Controller, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random states about the nominal model's joint range (±1 rad about mid-range where there are limits),
    velocities ±2 rad/s, references near the state, the law's states from its start scaled by ±[0, 2]."""
    n, ns = ctrl.nv, ctrl.n_states
    lim = ctrl.nominal.limits()
    lo = np.array([-1.0 if v is None or not np.isfinite(v) else v for v in lim["lower"]], dtype=float)
    hi = np.array([1.0 if v is None or not np.isfinite(v) else v for v in lim["upper"]], dtype=float)
    mid, half = (lo + hi) / 2, np.minimum((hi - lo) / 2, 1.0)
    q = mid + half * rng.uniform(-1, 1, (count, n))
    dq = rng.uniform(-2, 2, (count, n))
    R = np.stack(
        [q + rng.normal(0, 0.1, (count, n)), dq + rng.normal(0, 0.3, (count, n)), rng.normal(0, 1, (count, n))], axis=1
    )
    x0 = np.abs(ctrl.initial_state(0.0, q[0], dq[0], (R[0, 0], R[0, 1], R[0, 2]))) if ns else np.zeros(0)
    X = (x0 + 0.1) * rng.uniform(0, 2, (count, ns)) if ns else np.zeros((count, 0))
    Y = np.ascontiguousarray(np.concatenate([q, dq, X], axis=1))
    t = rng.uniform(0.0, 5.0, count)
    return t, Y, np.ascontiguousarray(R)


def check_against(ctrl: Controller, law: ExportedLaw, count: int = CHECK_STATES, seed: int = 0) -> dict[str, Any]:
    """The library's ``[τ, s, ẋ_c]`` against ``ctrl.step`` on ``count`` random states: the largest relative
    difference (|a − b| / max(1, |b|) over every entry), and on how many states both were finite."""
    rng = np.random.default_rng(seed)
    t, Y, R = _random_inputs(ctrl, rng, count)
    worst, finite = 0.0, 0
    for k in range(count):
        a = ctrl.step(float(t[k]), Y[k], R[k]).copy()
        try:
            b = law.step(float(t[k]), Y[k], R[k])
        except ExportError:
            b = np.full_like(a, np.nan)
        ok_a, ok_b = np.isfinite(a), np.isfinite(b)
        if not np.array_equal(ok_a, ok_b):
            return {"states": count, "max_rel_diff": math.inf, "finite_states": finite, "seed": seed}
        if ok_a.all():
            finite += 1
        diff = np.abs(a[ok_a] - b[ok_a]) / np.maximum(1.0, np.abs(a[ok_a]))
        worst = max(worst, float(diff.max(initial=0.0)))
    return {"states": count, "max_rel_diff": worst, "finite_states": finite, "seed": seed}


# ----------------------------------------------------------------------------- export
def export(
    controller: str,
    out: str | os.PathLike,
    *,
    arm: str | os.PathLike = "two_link",
    params: Mapping[str, Any] | None = None,
    params_file: str | os.PathLike | None = None,
    plugins: Sequence[str] = (),
    target: str = "host",
    period: float = 1e-3,
    rate_limit: float = 0.0,
    checks: int = CHECK_STATES,
) -> dict[str, Any]:
    """Export the law ``controller`` with its gains on ``arm``'s nominal model to the folder ``out``.

    Args:
        controller: a registered law's kind (built-in, or a plug-in's once ``plugins`` are loaded).
        out: the export folder (created; an earlier export there is replaced as a whole, atomically per file).
        arm: the nominal model: a robot name, a URDF, or an arm file (as ``load_robot(arm, nominal=True)``).
        params: parameter values (override those of ``params_file``).
        params_file: a TOML with a ``[params]`` table (``ftsmc tune``'s ``best.toml``).
        plugins: plug-in files or modules to load first (trusted code: loading runs them).
        target: the CPU the kernel is compiled for: ``"host"`` (this machine's, default) or an x86-64 level.
        period: the control period [s] the library is meant to run at (the first step's rate limit).
        rate_limit: the safety layer's torque-rate limit [N·m/s] per joint (0: none; libfranka's 1000).
        checks: random states the library is checked on against ``Controller.step`` (≥ 1).

    Returns:
        The manifest written to ``out/manifest.json``.

    Raises:
        ExportError: a law that cannot leave Python, a toolchain failure, or a library that disagrees with
            the law it was made from (nothing is written then).
    """
    if target not in TARGETS:
        raise UnknownNameError("target", target, list(TARGETS))
    period = _v.real("period", period)
    if not (0.0 < period <= 1.0):
        raise ParameterError("period", "lie in (0, 1] s (the control period the library runs at)", period)
    rate_limit = _v.real("rate_limit", rate_limit)
    if not (rate_limit >= 0.0 and math.isfinite(rate_limit)):
        raise ParameterError("rate_limit", "be a finite torque rate >= 0 [N·m/s] (0: no limit)", rate_limit)
    if isinstance(checks, bool) or not isinstance(checks, (int, np.integer)) or not 1 <= checks <= 10**6:
        raise ParameterError("checks", "be an integer in [1, 1e6] (random states to check the library on)", checks)
    plugins = [plugin_path(p) for p in plugins]
    for p in plugins:
        load_plugin(p)
    given: dict[str, Any] = {}
    if params_file is not None:
        kind, from_file = load_params_file(params_file)
        if kind is not None and kind != controller:
            raise ParameterError(
                "params_file", f"hold parameters of the exported law {controller!r}", f"{params_file} (of {kind!r})"
            )
        given.update(from_file)
    given.update(params or {})
    if controller not in REGISTRY:
        raise UnknownNameError(
            "controller",
            controller,
            sorted(REGISTRY) + ["(a plain Python callable law cannot be exported: it has no compiled kernel)"],
        )
    cls = REGISTRY[controller]
    nominal = load_robot(arm, nominal=True) if not isinstance(arm, Robot) else arm
    try:  # a plug-in's own code runs here: what it raises is its error, named as such (not a traceback of ours)
        ctrl = cls(nominal, **given)
        kernel = getattr(cls.kernel, "py_func", cls.kernel)
        x0 = _initial_state_table(ctrl)
        x_lo, x_hi = ctrl.state_bounds()
        settable = type(ctrl.params).settable()
    except FtsmcError:
        raise
    except Exception as exc:
        if cls.__module__.startswith("ftsmc."):
            raise
        raise PluginError(
            f"the plug-in law {controller!r} ({cls.__module__}) raised {type(exc).__name__}: {exc} while it was "
            "exported (building it, its initial state or its state bounds); fix the plug-in"
        ) from None
    manifest, cfg = _manifest_and_config(
        controller, cls, ctrl, kernel, nominal, arm, (x0, x_lo, x_hi), settable, plugins, params_file, period,
        rate_limit,
    )  # fmt: skip
    if not isinstance(out, (str, os.PathLike)) or not str(out).strip():
        raise ParameterError("out", "name the export folder (a path)", out)
    out = Path(out)
    bad = _io.file_in_the_way(out)
    if bad is not None:
        raise ParameterError("out", "be a folder (or a path to create one at)", str(bad))
    _check_out(out)
    return _build(controller, kernel.__module__, ctrl, manifest, cfg, out, target, plugins, checks)


def _manifest_and_config(controller, cls, ctrl, kernel, nominal, arm, states, settable, plugins, params_file, period,
                         rate_limit) -> tuple[dict[str, Any], dict[str, Any]]:  # fmt: skip
    """The export's manifest (what ``manifest.json`` says of the law, the arm, the safety layer) and the
    library's configuration (what ``law_config.c`` holds: the kernel's parameters, ranges, model, maps)."""
    x0, x_lo, x_hi = states
    names = type(ctrl.params).names()
    model_text = nominal.model.saveToString()
    limits = nominal.limits()
    effort = [math.inf if e is None or not e > 0 else float(e) for e in limits["effort"]]
    vidx, qidx, cont = nominal._vidx, nominal._qidx, nominal._cont  # the loop's joint maps (Controller.step's)
    manifest: dict[str, Any] = {
        "format": "ftsmc-export",
        "abi_version": ABI_VERSION,
        "ftsmc_version": __version__,
        "law": {
            "kind": controller,
            "label": cls.label,
            "form": ctrl.form,
            "params": ctrl.params.to_dict(),
            "n_states": ctrl.n_states,
            "state_names": ctrl.state_names(),
            "state_bounds": [[float(a), float(b)] for a, b in zip(x_lo, x_hi)],
            "model_terms": list(ctrl.model_terms),
            "settable": sorted(settable),
            "ranges": {k: [float(v[0]), float(v[1])] for k, v in settable.items()},
            "plugins": plugins,
            "kernel": f"{kernel.__module__}.{kernel.__qualname__}",
        },
        "arm": {
            "name": nominal.name,
            "source": _source(arm, nominal),
            "nv": nominal.nv,
            "nq": nominal.model.nq,
            "joints": list(nominal.joint_names),
            "effort_limits": [None if math.isinf(e) else e for e in effort],
            "model_sha256": hashlib.sha256(model_text.encode()).hexdigest(),
            "model_fnv1a64": f"{fnv1a(model_text):016x}",
        },
        "safety": {
            "torque_clip": "each joint's effort limit (none where the arm has none)",
            "rate_limit": rate_limit,
            "period": period,
            "safe_torque": "the last torque a successful step wrote (zero before the first)",
        },
        "params_file": None if params_file is None else str(Path(params_file).resolve()),
    }
    describe = json.dumps(
        {k: manifest[k] for k in ("abi_version", "ftsmc_version")}
        | {"law": {k: manifest["law"][k] for k in ("kind", "params", "n_states")}}
        | {"arm": {k: manifest["arm"][k] for k in ("name", "nv", "joints", "model_sha256")}},
        sort_keys=True,
    )
    cfg = {
        "describe": describe,
        "kind": controller,
        "nv": nominal.nv,
        "nq": nominal.model.nq,
        "n_states": ctrl.n_states,
        "accel": int(ctrl.form == "acceleration"),
        "terms": [int(c) for c in _term_codes(ctrl.model_terms)],
        "p": [float(v) for v in ctrl._p],
        "names": names,
        "settable": [int(n in settable) for n in names],
        "lo": [settable[n][0] if n in settable else -math.inf for n in names],  # only settable ones are read
        "hi": [settable[n][1] if n in settable else math.inf for n in names],
        "lo_open": [int(settable[n][2]) if n in settable else 1 for n in names],
        "hi_open": [int(settable[n][3]) if n in settable else 1 for n in names],
        "effort": effort,
        "x_lo": [float(v) for v in x_lo],
        "x_hi": [float(v) for v in x_hi],
        "x0": [float(v) for v in x0.ravel()],
        "vidx": [int(v) for v in vidx],
        "qidx": [int(v) for v in qidx],
        "cont": [int(v) for v in cont],
        "model_hash": fnv1a(model_text),
        "model_text": model_text,
        "period": period,
        "rate_limit": rate_limit,
    }
    return manifest, cfg


def _build(controller, module, ctrl, manifest, cfg, out: Path, target, plugins, checks) -> dict[str, Any]:
    """Compile the kernel, link the library, load it back and check it against ``Controller.step`` (where this
    machine can run its code), then put the folder in place of ``out`` as a whole; the manifest."""
    model_text = cfg["model_text"]
    with tempfile.TemporaryDirectory(prefix="ftsmc-export-") as tmp:
        work = Path(tmp)
        info = kernel_object(controller, module, work / "kernel.o", target, plugins)
        (work / "law_config.c").write_text(_config_source(cfg))
        build = work / "out"
        build.mkdir()
        _link(build, work, work / "kernel.o", work / "law_config.c")
        manifest["library_sha256"] = hashlib.sha256((build / LIBRARY).read_bytes()).hexdigest()
        (build / "model.txt").write_text(model_text)
        manifest["target"] = {
            "triple": info["triple"],
            "cpu": info["cpu"],
            "features": info["features"],
            "machine": platform.machine(),
            "requested": target,
            "needs": info["needs"],
        }
        _write_folder(build, manifest)  # the manifest again below, with the checks' figures
        lacking = host_lacks(target)
        if lacking:  # its code would die on an illegal instruction here: the load-back check cannot run
            manifest["checks"] = {
                "against_controller_step": None,
                "skipped": f"this machine cannot run {target} code (it lacks {', '.join(lacking)}): the library was "
                "not loaded back nor checked against Controller.step; check it on a machine of that level",
            }
            _write_folder(build, manifest)
            _replace_folder(build, out)
            return manifest
        law = ExportedLaw(build)
        found = check_against(ctrl, law, checks)
        del law
        manifest["checks"] = {"against_controller_step": found, "tolerance": 1e-12}
        if not found["max_rel_diff"] <= 1e-12:
            raise ExportError(
                f"the exported {controller} disagrees with Controller.step by {found['max_rel_diff']:.3g} (relative) "
                f"on {checks} random states (tolerance 1e-12): nothing written"
            )
        _write_folder(build, manifest)
        _replace_folder(build, out)
    return manifest


#: the CPU flags (as Linux's /proc/cpuinfo names them) each x86-64 level needs beyond the one below it
LEVEL_FLAGS = {
    "x86-64": (),
    "x86-64-v2": ("cx16", "lahf_lm", "popcnt", "sse4_1", "sse4_2", "ssse3"),
    "x86-64-v3": ("avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"),
    "x86-64-v4": ("avx512f", "avx512bw", "avx512cd", "avx512dq", "avx512vl"),
}


def host_flags() -> set[str] | None:
    """This machine's CPU flags (Linux's /proc/cpuinfo), or ``None`` where they cannot be read."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return None


def host_lacks(target: str) -> list[str]:
    """The CPU flags ``target``'s code needs that this machine lacks (none for ``host``, or where unknown)."""
    if target == "host":
        return []
    if platform.machine() not in ("x86_64", "AMD64"):
        return [f"an x86-64 CPU (this one is {platform.machine()})"]
    flags = host_flags()
    if flags is None:
        return []
    levels = list(LEVEL_FLAGS)
    need = [f for lv in levels[: levels.index(target) + 1] for f in LEVEL_FLAGS[lv]]
    return [f for f in need if f not in flags]


def _check_out(out: Path) -> None:
    """``out`` is new, empty, or an earlier export (its ``manifest.json`` says so): never a folder of the user's
    own files, which an export would overwrite or leave mixed with its own."""
    if not out.is_dir() or not any(out.iterdir()):
        return
    try:
        fmt = json.loads((out / "manifest.json").read_text(encoding="utf-8")).get("format")
    except (OSError, ValueError, AttributeError):
        fmt = None
    if fmt != "ftsmc-export":
        raise ParameterError(
            "out",
            "be a new or empty folder, or an earlier export (its manifest.json says format = ftsmc-export), which is "
            "replaced whole",
            str(out),
        )


def _replace_folder(build: Path, out: Path) -> None:
    """``out`` becomes a copy of ``build``, whole: the new export is copied beside it (files with the user's
    umask), then swapped in by renames (Ctrl-C held off between them); an earlier export there goes as a whole,
    no file of it left beside the new ones."""
    out = out.absolute()
    out.parent.mkdir(parents=True, exist_ok=True)
    token = _io.process_token()
    stage = out.parent / f".{out.name}.ftsmc-export-{token}"
    old = out.parent / f".{out.name}.ftsmc-replaced-{token}"
    mode = 0o777 & ~_io._umask()
    try:
        shutil.copytree(build, stage, copy_function=shutil.copyfile)
        for d in [stage, *(x for x in stage.rglob("*") if x.is_dir())]:
            os.chmod(d, mode)
        for f in stage.rglob("*"):
            if f.is_file():
                src = build / f.relative_to(stage)
                os.chmod(f, mode if os.access(src, os.X_OK) else mode & 0o666)
        with _io._signals_held():
            if out.exists():
                os.replace(out, old)
            os.replace(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)


def _source(arm: Any, nominal: Robot) -> str:
    """The arm as given: a name as it is, a file as its absolute path."""
    if isinstance(arm, Robot):
        return nominal.name
    text = str(arm)
    return str(Path(text).resolve()) if text.endswith((".urdf", ".toml")) else text


def _term_codes(terms: Sequence[str]) -> list[int]:
    return [int(c) for c in _compiled.term_codes(terms)]


def _write_folder(build: Path, manifest: dict[str, Any]) -> None:
    """The header, the CMake package, the C example and the manifest beside the library in ``build``."""
    c_side = _c_side()
    (build / "include").mkdir(exist_ok=True)
    shutil.copyfile(c_side / "ftsmc_law.h", build / "include" / "ftsmc_law.h")
    cmake = build / "lib" / "cmake" / "ftsmc_law"
    cmake.mkdir(parents=True, exist_ok=True)
    (cmake / "ftsmc_lawConfig.cmake").write_text((c_side / "ftsmc_lawConfig.cmake.in").read_text())
    (build / "example").mkdir(exist_ok=True)
    shutil.copyfile(c_side / "example.c", build / "example" / "example.c")
    shutil.copyfile(c_side / "example_CMakeLists.txt", build / "example" / "CMakeLists.txt")
    files = sorted(str(f.relative_to(build)) for f in build.rglob("*") if f.is_file() and f.name != "manifest.json")
    manifest["files"] = files + ["manifest.json"]
    (build / "manifest.json").write_text(json.dumps(_io.json_ready(manifest), indent=2, sort_keys=True) + "\n")


class _CallableModule(types.ModuleType):
    """``ftsmc.export(...)`` is :func:`export` (the module stays a module: ``ftsmc.export.ExportedLaw``)."""

    def __call__(self, *args: Any, **kwargs: Any) -> dict[str, Any]:
        return export(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

__all__ = ["CHECK_STATES", "ExportError", "ExportedLaw", "TARGETS", "check_against", "export", "fnv1a"]
