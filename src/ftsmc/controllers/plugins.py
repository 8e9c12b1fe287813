"""Loading a user's law from a Python file or module (``plugins`` in a scenario, ``--plugin`` on
the command line): importing it defines its :class:`~ftsmc.controllers.Controller` subclass,
which registers itself.

**A plug-in is trusted code**: loading it runs it, with your rights. So does loading a scenario, a
sweep file or a run file (``.npz``) that names plug-ins (``Scenario.load``, ``Scenario.from_result``,
``ftsmc simulate``, ``sweep``, ``compare``, ``tune``): load only those you would run as a script.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

from ..errors import FtsmcError, PluginError


def plugin_path(spec: str) -> str:
    """``spec`` as it is stored: a ``.py`` file as an absolute path, a module name as given."""
    if not isinstance(spec, str) or not spec:
        raise PluginError(f"a plugin is a .py file or a module name; got {spec!r}")
    return str(Path(spec).resolve()) if spec.endswith(".py") else spec


def load_plugin(spec: str) -> ModuleType:
    """Import the law(s) in ``spec``: a ``.py`` file (by path) or an importable module name.

    A file is imported once per process under its stem as module name (``laws/my_law.py`` is
    ``my_law``, as ``import my_law`` would name it), so that numba's on-disk cache of its kernels
    and the pickled classes sent to worker processes refer to one module name wherever the file is
    loaded; only when another module already holds that name is a name derived from the path used.
    """
    spec = plugin_path(spec)
    if not spec.endswith(".py"):
        try:
            return importlib.import_module(spec)
        except ImportError as exc:
            raise PluginError(f"plugin module {spec!r} cannot be imported: {exc}") from None
    path = Path(spec)
    if not path.is_file():
        raise PluginError(f"plugin file not found: {path}")
    name = path.stem
    held = sys.modules.get(name)
    if held is None and name.isidentifier() and _installed(name):
        # a plug-in named like an installed module (tqdm.py) must not take that module's name
        name = f"ftsmc_plugin_{path.stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
        held = sys.modules.get(name)
        if held is not None:
            return held
    elif held is not None:
        if Path(getattr(held, "__file__", "") or "").resolve() == path:
            return held
        name = f"ftsmc_plugin_{path.stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
        if name in sys.modules:
            return sys.modules[name]
    elif not name.isidentifier():
        name = f"ftsmc_plugin_{hashlib.sha1(str(path).encode()).hexdigest()[:8]}"
    mod_spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(mod_spec)  # type: ignore[arg-type]
    sys.modules[name] = module
    try:
        mod_spec.loader.exec_module(module)  # type: ignore[union-attr]
    except FtsmcError:
        del sys.modules[name]
        raise
    except Exception as exc:  # the user's code: report what it raised, where
        del sys.modules[name]
        raise PluginError(f"plugin {path} failed to import: {type(exc).__name__}: {exc}") from exc
    except SystemExit as exc:  # sys.exit() in a plug-in must not end ftsmc quietly, as if it had succeeded
        del sys.modules[name]
        raise PluginError(
            f"plugin {path} tried to exit the interpreter while it was imported "
            f"(SystemExit({exc.code!r})); a plug-in defines laws, it does not run a program"
        ) from None
    return module


def _installed(name: str) -> bool:
    """Whether ``name`` is importable as something else than a plug-in (an installed package or module)."""
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


__all__ = ["PluginError", "load_plugin", "plugin_path"]
