"""Dataset engine: recipes, generation, storage, loading."""

from __future__ import annotations

from typing import Any

__all__ = ["load", "FaultDataset", "DatasetError"]


def __getattr__(name: str) -> Any:
    """``load``, ``FaultDataset`` and ``DatasetError`` on first use, so that importing the package (e.g. for
    its recipes) does not import pyarrow."""
    if name in ("load", "FaultDataset"):
        from ema_env.data import dataset

        return getattr(dataset, name)
    if name == "DatasetError":
        from ema_env.data.store import DatasetError

        return DatasetError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
