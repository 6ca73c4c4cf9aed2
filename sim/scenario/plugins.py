"""User plugins: Python files or modules that register their own beamformers, metrics,
localisers, room engines, scene generators and head models.

A scenario lists them under the top-level key ``plugins:`` (a path to a ``.py`` file,
relative to the scenario, or an importable module name). Importing a plugin runs its
``@beamforming.register``, ``@sim.metrics.register_metric``,
``@sim.localize.register_localizer``, ``@sim.room.register_engine`` and
``@sim.scenario.register_scene_generator`` and ``@sim.head.register_head_model``
decorators, so its methods, metrics, localisers, engines, scene generators and head
models are known by name to every runner. Each runner imports the
scenario's plugins with :func:`import_plugins` in the main process (at load, so that the
names are validated before any work) and in every worker, before any work.

A plugin file is imported under a module name derived from its absolute path
(``headroom_plugin_<stem>_<hash>``), the same in every process, so that its functions
pickle between processes.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from beamforming.registry import METHODS
from sim.head.registry import HEAD_MODELS
from sim.localize.registry import LOCALIZERS
from sim.metrics.registry import METRICS
from sim.room.engines import ENGINES
from sim.scenario.generators import SCENE_GENERATORS

__all__ = ["import_plugins", "resolve_plugin", "is_plugin_path", "PluginWarning"]

#: The plugins imported in this process: spec -> module name.
_IMPORTED: dict[str, str] = {}
#: Every registry a plugin may extend (a failed import is rolled back in each).
REGISTRIES = {"methods": METHODS, "metrics": METRICS, "localizers": LOCALIZERS,
              "engines": ENGINES, "scene generators": SCENE_GENERATORS,
              "head_models": HEAD_MODELS}


class PluginWarning(UserWarning):
    """A plugin that imported but registered no method and no metric."""


def is_plugin_path(spec: str) -> bool:
    """Whether ``spec`` names a file (ends in ``.py`` or holds a path separator) rather
    than an importable module."""
    return spec.endswith(".py") or "/" in spec or "\\" in spec


def resolve_plugin(spec: str, base_dir) -> str:
    """``spec`` as :func:`import_plugins` takes it: a file path made absolute against
    ``base_dir`` (the scenario's folder), a module name unchanged."""
    if not is_plugin_path(spec):
        if not (Path(base_dir) / spec).is_file():
            return spec
        # a file beside the scenario (e.g. notes.txt), not a module: refused as a file
    p = Path(spec).expanduser()
    return str(p if p.is_absolute() else (Path(base_dir) / p).resolve())


def _module_name(path: Path) -> str:
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:10]
    stem = "".join(c if c.isalnum() else "_" for c in path.stem)
    return f"headroom_plugin_{stem}_{digest}"


def _import_file(path: Path) -> str:
    if path.is_dir():
        raise ValueError(f"{str(path)!r} is a directory; pass a .py file or a module name")
    if not path.is_file():
        raise FileNotFoundError(f"no such file {str(path)!r} (a plugin path in a scenario "
                                "is relative to the scenario file)")
    name = _module_name(path)
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ValueError(f"{str(path)!r} is not a Python file; a plugin file ends in .py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return name


def _import_one(spec: str) -> str:
    if is_plugin_path(spec) or Path(spec).is_absolute():
        path = Path(spec)
        if not path.is_absolute():
            raise ValueError("a plugin file must be given as an absolute path here "
                             "(a scenario resolves it against its own folder)")
        return _import_file(path)
    if not all(part.isidentifier() for part in spec.split(".")):
        raise ValueError("not a module name (a.b.c) nor a .py file")
    return importlib.import_module(spec).__name__


def _error(message: str, source: str):
    # sim.scenario (whose load imports this module) is initialised by now; importing its
    # errors at the top would run sim/scenario/__init__.py while this module is half done.
    from sim.scenario.errors import ScenarioError

    return ScenarioError([("plugins", message)], source)


def import_plugins(specs: Sequence[str], *, source: str = "<plugins>",
                   warn_empty: bool = False) -> None:
    """Import every plugin of ``specs`` (absolute ``.py`` paths or module names) once.

    Idempotent: a plugin already imported in this process is not imported again. A
    plugin that fails leaves nothing registered (its methods, metrics, localisers,
    engines and scene generators are removed again), so the names stay as before. ``warn_empty``: a plugin
    that registers nothing gets a one-line :class:`PluginWarning` (at load; the workers
    stay quiet).

    Raises
    ------
    ScenarioError
        One line ``<source>: plugins: ...`` naming the plugin and the cause: a missing
        file, an exception while importing it (e.g. a method or metric name that is
        registered already).
    """
    for spec in specs:
        if not isinstance(spec, str) or not spec:
            raise _error(f"a plugin is a .py path or a module name, got {spec!r}", source)
        if spec in _IMPORTED:
            continue
        before = {k: set(reg) for k, reg in REGISTRIES.items()}
        try:
            _IMPORTED[spec] = _import_one(spec)
        except (Exception, SystemExit) as exc:
            for k, reg in REGISTRIES.items():
                for name in set(reg) - before[k]:
                    del reg[name]
            cause = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise _error(f"plugin {spec!r} failed to import: {type(exc).__name__}: "
                         f"{cause}", source) from None
        if warn_empty and all(set(reg) == before[k] for k, reg in REGISTRIES.items()):
            # lineno 0: no source line is printed, so the warning is one line
            warnings.warn_explicit(
                f"{source}: plugins: plugin {spec!r} registered nothing (decorate its "
                "functions with @beamforming.register, @sim.metrics.register_metric, "
                "@sim.localize.register_localizer, @sim.room.register_engine or "
                "@sim.scenario.register_scene_generator or @sim.head.register_head_model, "
                "or remove it from plugins:)", PluginWarning, spec, 0)
