"""The package's compiled-code cache: where it lives, and that code compiled from other sources is never
loaded, whichever file changed."""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import ema_env
from ema_env import numba_cache
from ema_env.physics.friction import karam_friction_magnitude_n

PACKAGE = Path(ema_env.__file__).resolve().parent

# eq. 7 at 0.05 m/s, no load: its Stribeck term goes through `exp_neg`, which lives in another file
_FRICTION = ("from ema_env.physics.friction import karam_friction_magnitude_n as f; "
             "print(repr(f(0.05, 0.0, 0.0, 1.0, 1000.0, 2000.0, 0.01, 0.0, 0.0)))")


def _run(code: str, cwd: Path, cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "EMA_ENV_CACHE_DIR": str(cache), "PYTHONPATH": str(cwd)}
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300, check=True)


def test_a_change_in_an_inlined_file_is_never_served_stale(tmp_path):
    """A law cached from friction.py inlines exp_neg from numerics.py; editing numerics.py alone (numba's own
    cache keys on friction.py only) must change the result of the next process."""
    copy = tmp_path / "src"
    shutil.copytree(PACKAGE, copy / "ema_env", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    first = _run(_FRICTION, copy, cache)
    assert "ema_env: compiling" in first.stderr                     # the cold compile is announced
    again = _run(_FRICTION, copy, cache)
    assert again.stdout == first.stdout and "compiling" not in again.stderr   # loaded, not recompiled
    numerics = copy / "ema_env" / "physics" / "numerics.py"
    numerics.write_text(numerics.read_text().replace("return EXP_NEG_TABLE[j] * poly",
                                                     "return 2.0 * EXP_NEG_TABLE[j] * poly"))
    changed = _run(_FRICTION, copy, cache)
    stribeck = float(first.stdout) - 1000.0
    assert float(changed.stdout) == pytest.approx(1000.0 + 2.0 * stribeck, rel=1e-12)
    assert len([d for d in cache.iterdir() if d.is_dir()]) == 2      # one directory per source version


def test_cache_root_follows_the_documented_order(monkeypatch, tmp_path):
    monkeypatch.setenv("EMA_ENV_CACHE_DIR", str(tmp_path / "mine"))
    assert numba_cache.cache_root() == (tmp_path / "mine", True)
    monkeypatch.delenv("EMA_ENV_CACHE_DIR")
    monkeypatch.setattr(numba_cache.config, "CACHE_DIR", str(tmp_path / "numba"))
    assert numba_cache.cache_root() == (tmp_path / "numba" / "ema_env", True)
    monkeypatch.setattr(numba_cache.config, "CACHE_DIR", "")
    root, shared = numba_cache.cache_root()
    if numba_cache._writable(PACKAGE / "__pycache__" / "numba"):
        assert (root, shared) == (PACKAGE / "__pycache__" / "numba", False)
    monkeypatch.setattr(numba_cache, "_writable", lambda directory: False)      # a read-only installation
    root, shared = numba_cache.cache_root()
    assert shared and root.name == "ema_env" and PACKAGE not in root.parents


def test_package_functions_are_cached_under_the_sources_hash():
    cache_path = Path(karam_friction_magnitude_n._cache._cache_path)
    assert numba_cache.SOURCES_HASH in cache_path.parts
    assert cache_path == numba_cache.cache_dir() / "physics"
    assert karam_friction_magnitude_n._cache._impl.locator.get_source_stamp() == numba_cache.SOURCES_HASH


def test_sources_are_the_modules_compiled_code_can_see():
    """Every module with compiled code and what it imports from the package (found from the imports, so a
    new law or layout module is covered without a list to keep), and not the modules it never sees."""
    names = {p.relative_to(PACKAGE).as_posix() for p in numba_cache.compiled_sources()}
    assert {"kernel/model.py", "kernel/batch.py", "kernel/layout.py", "physics/friction.py", "physics/numerics.py",
            "params.py", "levels.py", "envs/engine.py", "envs/passes.py", "envs/layout.py", "envs/task_fd.py",
            "sensors.py", "jit.py", "pipeline.py"} <= names
    assert not names & {"cli.py", "reproduce.py", "data/generate.py", "data/recipe.py", "__init__.py"}
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text()
        if "from ema_env.jit import" in text or "from numba" in text:
            assert path.relative_to(PACKAGE).as_posix() in names, path


def test_prune_removes_other_versions_of_the_own_root_and_old_ones_of_a_shared_root(tmp_path):
    current, other, old = (tmp_path / name for name in (numba_cache.SOURCES_HASH, "0" * 16, "1" * 16))
    for d in (current, other, old):
        d.mkdir()
    (tmp_path / "not-a-version").mkdir()
    stale = time.time() - (numba_cache.STALE_AFTER_DAYS + 1) * 86400.0
    os.utime(old, (stale, stale))
    numba_cache._prune(tmp_path, shared=True)
    assert current.exists() and other.exists() and not old.exists()
    numba_cache._prune(tmp_path, shared=False)
    assert current.exists() and not other.exists() and (tmp_path / "not-a-version").exists()
