"""A law's kernel as native code, from its one definition: the numba ``@cfunc`` entry the closed loop calls
(:func:`ftsmc.controllers.base._entry`), compiled afresh in a child process (numba gives the LLVM IR only of
code it compiled itself, never of code loaded from its cache), its IR (``CFunc.inspect_llvm()``, numba's
public API) turned into an object file by llvmlite for a named CPU, its entry renamed ``ftsmc_law_kernel``.

The object may call only the C library (``memcpy``, ``memset``, ``memmove``), the maths library and numba's
``NRT_MemInfo_call_dtor`` (which the runtime defines: the kernel's arrays are views without meminfo, never
freed). A kernel whose code allocates (``np.empty``, numba's ``NRT_MemInfo_alloc*``) or calls numba's helpers
(``np.linalg``'s LAPACK, ``numba_*``) needs Python at run time and is refused, naming what it calls.

Run as ``python -m ftsmc.export.native KIND OUT.o CPU [PLUGIN ...]`` (by :func:`kernel_object`); it prints
one JSON line: the symbols the object needs, the target triple, CPU and features.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import inspect
import json
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any

from .._io import cache_dir
from .._version import __version__
from ..controllers import REGISTRY
from ..controllers._jit import materialize
from ..controllers.base import _fresh_entry
from ..controllers.plugins import load_plugin
from ..errors import FtsmcError

#: what an exported kernel may call outside itself: libc's memory functions and libm
ALLOWED_SYMBOLS = frozenset(
    {"memcpy", "memset", "memmove", "NRT_MemInfo_call_dtor", "NRT_decref", "NRT_incref"}
    | {
        f + s
        for f in (
            "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh",
            "atanh", "exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "pow", "sqrt", "cbrt", "hypot",
            "fmod", "floor", "ceil", "trunc", "round", "rint", "nearbyint", "fabs", "copysign", "ldexp", "frexp",
            "erf", "erfc", "lgamma", "tgamma", "fmin", "fmax",
        )  # fmt: skip
        for s in ("", "f")
    }
)  # fmt: skip
#: the CPUs an export may target: the host's own, or an x86-64 micro-architecture level
TARGETS = ("host", "x86-64", "x86-64-v2", "x86-64-v3", "x86-64-v4")
KERNEL_SYMBOL = "ftsmc_law_kernel"


class ExportError(FtsmcError):
    """A law that cannot leave Python, or a toolchain step that failed (its own message)."""


def _emit(kind: str, out: str, cpu: str, plugins: list[str]) -> dict[str, Any]:
    """In the child: import the law, compile its entry afresh, emit the object; what it needs, as a dict."""
    import llvmlite.binding as llvm  # the child's only: numba's own LLVM binding

    for p in plugins:
        load_plugin(p)
    materialize()
    entry = _fresh_entry(REGISTRY[kind].kernel)
    ir = entry.inspect_llvm()
    module = llvm.parse_assembly(ir)
    module.verify()
    fn = module.get_function(entry.native_name)
    fn.name = KERNEL_SYMBOL
    needs = sorted({f.name for f in module.functions if f.is_declaration and not f.name.startswith("llvm.")})
    triple = llvm.get_process_triple()
    target = llvm.Target.from_triple(triple)
    if cpu == "host":
        name, features = llvm.get_host_cpu_name(), llvm.get_host_cpu_features().flatten()
    else:
        name, features = cpu, ""
    machine = target.create_target_machine(cpu=name, features=features, opt=3, reloc="pic", codemodel="default")
    module.triple = triple
    Path(out).write_bytes(machine.emit_object(module))
    return {"needs": needs, "triple": triple, "cpu": name, "features": features, "ir_bytes": len(ir)}


def kernel_object(kind: str, kernel_module: str, out: Path, cpu: str, plugins: list[str]) -> dict[str, Any]:
    """The kernel of the registered law ``kind`` as an object file at ``out`` for ``cpu`` (one of
    :data:`TARGETS`), compiled in a child process with its own numba cache; cached by the kernel's module
    source, numba's and llvmlite's versions and the CPU in ``$FTSMC_CACHE_DIR/export``. Raises
    :class:`ExportError` if the code calls anything outside :data:`ALLOWED_SYMBOLS`."""
    src = ""
    mod = sys.modules.get(kernel_module)
    if mod is not None:
        try:
            src = inspect.getsource(mod)
        except (OSError, TypeError):
            src = ""
    versions = [importlib.metadata.version(d) for d in ("numba", "llvmlite")]
    key = hashlib.sha256("\0".join([kind, kernel_module, src, __version__, cpu, *versions, *plugins]).encode())
    cache = cache_dir("export")
    cached = cache / f"{kind}-{key.hexdigest()[:20]}" if (cache is not None and src) else None
    if cached is not None and (cached / "kernel.o").is_file() and (cached / "kernel.json").is_file():
        info = _cached_entry(cached)
        if isinstance(info, dict):
            shutil.copyfile(cached / "kernel.o", out)
            return _checked(kind, info)
        if info == "damaged":
            warnings.warn(  # a kill or a full disk cut it: rebuilt, never a traceback on every later export
                f"the cached {kind!r} kernel in {cached} is damaged (cut or corrupt); it is built again",
                stacklevel=2,
            )
        shutil.rmtree(cached, ignore_errors=True)  # damaged, or written by an earlier ftsmc: built again
    with tempfile.TemporaryDirectory(prefix="ftsmc-export-numba-") as numba_cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=numba_cache, FTSMC_CACHE_DIR=os.path.join(numba_cache, "ftsmc"))
        proc = subprocess.run(
            [sys.executable, "-m", "ftsmc.export.native", kind, str(out), cpu, *plugins],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
    if proc.returncode != 0 or not proc.stdout.strip():
        tail = (proc.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise ExportError(f"compiling the {kind!r} kernel to native code failed: {tail}")
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    _checked(kind, info)
    if cached is not None:
        try:
            cached.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(out, cached / ".kernel.o.tmp")
            os.replace(cached / ".kernel.o.tmp", cached / "kernel.o")
            digest = hashlib.sha256((cached / "kernel.o").read_bytes()).hexdigest()
            (cached / ".kernel.json.tmp").write_text(json.dumps({**info, "object_sha256": digest}))
            os.replace(cached / ".kernel.json.tmp", cached / "kernel.json")
        except OSError:
            pass
    return info


def _cached_entry(cached: Path) -> dict[str, Any] | str:
    """A cache entry's description; ``"damaged"`` where its JSON is unreadable or lacks what an entry holds, or its
    object is not the one it describes (its SHA-256); ``"stale"`` where an earlier ftsmc wrote it (no hash)."""
    try:
        info = json.loads((cached / "kernel.json").read_text(encoding="utf-8"))
        obj = (cached / "kernel.o").read_bytes()
    except (OSError, ValueError):  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        return "damaged"
    keys = ("needs", "triple", "cpu", "features")
    if not isinstance(info, dict) or any(k not in info for k in keys) or not isinstance(info["needs"], list):
        return "damaged"
    if "object_sha256" not in info:
        return "stale"
    if hashlib.sha256(obj).hexdigest() != info["object_sha256"]:
        return "damaged"
    return {k: v for k, v in info.items() if k != "object_sha256"}


def _checked(kind: str, info: dict[str, Any]) -> dict[str, Any]:
    bad = [s for s in info["needs"] if s not in ALLOWED_SYMBOLS]
    if bad:
        heap = [s for s in bad if s.startswith("NRT_")]
        why = (
            "allocates on the heap (numba's runtime: np.empty, np.zeros, array expressions; use "
            "ftsmc.controllers.stack_empty for scratch)"
            if heap
            else "calls code that lives in Python's process (numba's helpers: np.linalg, random, …)"
        )
        raise ExportError(
            f"the law {kind!r} cannot be exported: its compiled code {why}; it calls {', '.join(bad[:6])}. "
            "An exported law runs without Python and without heap allocation after create"
        )
    return info


def main(argv: list[str]) -> int:
    kind, out, cpu, *plugins = argv
    print(json.dumps(_emit(kind, out, cpu, plugins)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
