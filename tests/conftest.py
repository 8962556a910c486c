"""Fixtures shared by the test modules."""

from pathlib import Path

import pytest

MINI = Path(__file__).resolve().parent.parent / "datasets" / "ema-fdi-mini.toml"


@pytest.fixture(scope="session")
def mini_dataset(tmp_path_factory) -> tuple:
    """``datasets/ema-fdi-mini.toml`` generated once for the session (1 worker): (recipe, root)."""
    pytest.importorskip("pyarrow")
    from ema_env.data.generate import generate
    from ema_env.data.recipe import load_recipe
    recipe = load_recipe(MINI)
    root = tmp_path_factory.mktemp("ema-fdi-mini")
    generate(recipe, root, workers=1, progress=False, recipe_text=MINI.read_text())
    return recipe, root
