"""Fixtures and helpers shared by the test modules."""

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

import pytest

MINI = Path(__file__).resolve().parent.parent / "ema_env" / "data" / "recipes" / "ema-fdi-mini.toml"


@pytest.fixture(scope="session")
def mini_dataset(tmp_path_factory) -> tuple:
    """``ema_env/data/recipes/ema-fdi-mini.toml`` generated once for the session (1 worker): (recipe, root)."""
    pytest.importorskip("pyarrow")
    from ema_env.data.generate import generate
    from ema_env.data.recipe import load_recipe
    recipe = load_recipe(MINI)
    root = tmp_path_factory.mktemp("ema-fdi-mini")
    generate(recipe, root, workers=1, progress=False, recipe_text=MINI.read_text())
    return recipe, root


def import_script(path: Path, name: str) -> ModuleType:
    """A benchmark script imported as module ``name``; the thread variables its import sets, and the path it
    adds, are undone."""
    saved_env, saved_path = dict(os.environ), list(sys.path)
    sys.path.insert(0, str(path.parent))
    try:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module                 # its dataclasses look their module up
        spec.loader.exec_module(module)
    finally:
        os.environ.clear()
        os.environ.update(saved_env)
        sys.path[:] = saved_path
    return module
