"""Where the package's compiled machine code is cached, how it is invalidated, and the cold-compile notice.

Numba keys a cached function on its own source file only, but the kernel inlines the physics laws, the
parameter layout and the levels from other files, and the environments' compiled passes link the kernel
in: a change in any of those files would otherwise load stale machine code (silently wrong physics).
So every compiled function of `ema_env` is cached under a directory named by `SOURCES_HASH`, a hash of the
package's compiled sources (`compiled_sources`: every module that uses numba, and every package module
those import, found from their import statements) and of the numba version, and that hash is also the
source stamp numba checks in each cache index: code compiled from other sources is never found, wherever
it lies. Modules that compiled code never sees (the command line, the dataset engine, the reproduction of
the paper) can change without a recompile.

The cache root, the first that applies:

1. ``EMA_ENV_CACHE_DIR``, if set;
2. ``NUMBA_CACHE_DIR``/ema_env, if numba's cache directory is set;
3. ``__pycache__/numba`` inside the installed package, if it is writable;
4. the user-wide cache directory (``~/.cache/ema_env`` on Linux).

To share the compiled code across workers (a Dask cluster, CI jobs, notebook kernels), point
``EMA_ENV_CACHE_DIR`` at a directory they all reach: the first worker compiles, the others load. Numba
keys each entry on the processor too, so machines of different kinds can share one root. Sub-directories
of other source versions are removed from an in-package root at import, and from a shared root once
unused for `STALE_AFTER_DAYS` days.

The first compile of a process prints one line to stderr (`COMPILE_NOTICE`), so that the wait of a first
run is not silent.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import time
from pathlib import Path

import numba
from numba.core import caching, config, event
from numba.core.caching import _CacheLocator
from numba.misc.appdirs import AppDirs

__all__ = ["PACKAGE", "SOURCES_HASH", "STALE_AFTER_DAYS", "cache_root", "cache_dir", "compiled_sources"]

PACKAGE = Path(__file__).resolve().parent
STALE_AFTER_DAYS = 7
COMPILE_NOTICE = ("ema_env: compiling {what} for this machine, about 10 s a model level or environment task on "
                  "one core (once: later processes load it from {where})")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


#: Import statements, read as text (a full parse of the package costs more than the rest of ``import ema_env``):
#: ``from`` with its leading dots, module and names (parenthesised or not), and plain ``import``. A match in a
#: docstring can only add a module to `compiled_sources`, never drop one.
_FROM = re.compile(r"^[ \t]*from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n]*)", re.M)
_IMPORT = re.compile(r"^[ \t]*import[ \t]+([\w., \t]+)", re.M)


def _names(text: str) -> list[str]:
    """The imported names of an import list (comments, parentheses and ``as`` aliases dropped)."""
    text = re.sub(r"#[^\n]*", "", text).strip("() \t\n")
    return [item.split()[0] for item in text.replace("\n", " ").split(",") if item.strip()]


def _imports(path: Path, modules: dict[str, Path]) -> tuple[set[str], bool]:
    """The package modules ``path`` imports, and whether it imports numba (directly or through ema_env.jit)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    source = path.read_text()
    targets = [t for m in _IMPORT.finditer(source) for t in _names(m.group(1))]
    for dots, base, names in _FROM.findall(source):
        if dots:
            anchor = package.split(".")[:len(package.split(".")) - len(dots) + 1]
            base = ".".join(anchor + ([base] if base else []))
        targets += [f"{base}.{alias}" if f"{base}.{alias}" in modules else base for alias in _names(names)]
    found: set[str] = set()
    uses_numba = False
    for target in targets:
        uses_numba |= target == "numba" or target.startswith(("numba.", "ema_env.jit"))
        while target:
            if target in modules and target != name:
                found.add(target)
                break
            target = target.rpartition(".")[0]
    return found, uses_numba


def compiled_sources() -> list[Path]:
    """The package's sources that can end up in compiled code, in a fixed order: the modules that use
    numba, and the package modules they import, transitively (their constants, layouts and laws are
    frozen into the machine code). Read from the import statements, not kept by hand."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {name: _imports(path, modules) for name, path in modules.items()}
    todo = [name for name, (_, uses_numba) in graph.items() if uses_numba]
    keep: set[str] = set()
    while todo:
        name = todo.pop()
        if name not in keep:
            keep.add(name)
            todo.extend(graph[name][0])
    return sorted((modules[name] for name in keep), key=lambda p: p.relative_to(PACKAGE).as_posix())


def _sources_hash() -> str:
    digest = hashlib.sha256(numba.__version__.encode())
    for path in compiled_sources():
        digest.update(path.relative_to(PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


#: Hash of the package's sources and the numba version: the name of the cache's sub-directory.
SOURCES_HASH = _sources_hash()


def _writable(directory: Path) -> bool:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = directory / f".write-probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


def cache_root() -> tuple[Path, bool]:
    """The cache root (see the module's docstring) and whether it is shared (not the package's own)."""
    if os.environ.get("EMA_ENV_CACHE_DIR"):
        return Path(os.environ["EMA_ENV_CACHE_DIR"]).expanduser(), True
    if config.CACHE_DIR:
        return Path(config.CACHE_DIR).expanduser() / "ema_env", True
    in_tree = PACKAGE / "__pycache__" / "numba"
    if _writable(in_tree):
        return in_tree, False
    return Path(AppDirs(appname="ema_env", appauthor=False).user_cache_dir), True


def cache_dir() -> Path:
    """The directory of this source version's compiled code."""
    return cache_root()[0] / SOURCES_HASH


def _prune(root: Path, shared: bool) -> None:
    """Remove the compiled code of other source versions (best effort)."""
    if not root.is_dir():
        return
    oldest = time.time() - STALE_AFTER_DAYS * 86400.0
    for entry in root.iterdir():
        if entry.name == SOURCES_HASH or not entry.is_dir() or len(entry.name) != len(SOURCES_HASH):
            continue
        try:
            if not shared or entry.stat().st_mtime < oldest:
                shutil.rmtree(entry)
        except OSError:
            pass


class _PackageCacheLocator(_CacheLocator):
    """Numba cache locator of the package's functions: `cache_dir`, stamped with `SOURCES_HASH`."""

    def __init__(self, py_func, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        relative = Path(py_file).resolve().parent.relative_to(PACKAGE)
        self._cache_path = str(cache_dir() / relative)

    def get_cache_path(self) -> str:
        return self._cache_path

    def get_source_stamp(self) -> str:
        return SOURCES_HASH

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file: str):
        try:
            Path(py_file).resolve().relative_to(PACKAGE)
        except (ValueError, OSError):
            return None
        return cls(py_func, py_file)


class _ColdCompileNotice(event.Listener):
    """Prints `COMPILE_NOTICE` when an `ema_env` function is the first of the process to start compiling."""

    def __init__(self) -> None:
        self.depth = 0
        self.told = False

    def on_start(self, ev: event.Event) -> None:
        self.depth += 1
        dispatcher = ev.data.get("dispatcher")
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if not self.told and self.depth == 1 and module.split(".")[0] == "ema_env":
            self.told = True
            name = f"{module}.{dispatcher.py_func.__name__}"
            print(COMPILE_NOTICE.format(what=name, where=cache_dir()), file=sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        self.depth -= 1


_LOCATORS = (getattr(caching, "CacheImpl", None) or caching._CacheImpl)._locator_classes  # renamed in numba 0.61
if _PackageCacheLocator not in _LOCATORS:
    _LOCATORS.insert(0, _PackageCacheLocator)
    event.register("numba:compile", _ColdCompileNotice())
    _prune(*cache_root())
