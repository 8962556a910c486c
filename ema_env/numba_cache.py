"""Invalidation of numba's on-disk cache across files.

Numba keys a cached function on its own source file only. The kernel inlines the physics laws and the
parameter layout from other files, and the environments' compiled step links the kernel in, so a change in
any of those files would otherwise load stale machine code (silently wrong physics).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Iterable

PACKAGE = Path(__file__).resolve().parent


def kernel_sources() -> list[Path]:
    """The files whose code ends up in the compiled kernel."""
    return sorted([*(PACKAGE / "kernel").glob("*.py"), *(PACKAGE / "physics").glob("*.py"), PACKAGE / "params.py"])


def drop_stale_cache(module_file: str | Path, sources: Iterable[Path]) -> None:
    """Delete the numba cache of ``module_file`` unless it was built from the current ``sources``
    (a sha256 stamp next to it). Call at import, before any of the module's functions is compiled."""
    module = Path(module_file).resolve()
    digest = hashlib.sha256(b"".join(Path(p).read_bytes() for p in [*sources, module])).hexdigest()
    cache = module.parent / "__pycache__"
    stamp = cache / f"{module.stem}.sources.sha256"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        for stale in cache.glob(f"{module.stem}.*.nb[ic]"):
            stale.unlink()
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only installation: numba then does not cache either
        pass
