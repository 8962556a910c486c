"""How the package's code is compiled by numba: the one place that sets the jit options.

Every compiled function of `ema_env` is declared with one of these decorators:

- `compiled`: a compiled function that Python may call (physics laws, entry points, the env's passes).
- `internal`: a compiled function called only by other compiled code: numba builds no CPython and no C
  wrapper for it, which for the functions taking large tuples is a quarter of their compile time.
- `inlined`: a helper of compiled code only, inlined by LLVM into its callers (the environments'
  per-sub-env passes: a call that passes the arena's arrays costs more than the work it does).
- `model`: a function of the one-scenario model (`ema_env.kernel.model`), inlined likewise. Numba compiles
  it once, on its own, and marks it ``alwaysinline`` for LLVM, so that each level's hot loop gets the
  whole step inlined (no call inside the vectorised scenario loop) at the price of LLVM inlining, not of
  numba re-typing the model at every call site. Numba's own ``inline="always"`` is not used for that
  reason: it re-types the inlined body at each call site and made a first run compile for minutes.
- `hot_loop`: a batch loop of the kernel, compiled by `ema_env.pipeline.KernelCompiler`
  (``noalias``, loop interleaving, preferred vector width; see there), and inlined like `model` into its
  level's entry.

`inlined`, `model` and `hot_loop` functions are `internal` too.

Options common to all: machine code cached on disk (``cache=True``; where, and how to share it, in
`ema_env.numba_cache`), ``error_model="numpy"`` (a division by zero gives inf/NaN, which the kernel's
blow-up check reports, instead of raising inside compiled code), no fast-math (results must be
bit-identical in every SIMD lane and in scalar code).
"""

from __future__ import annotations

from typing import Any, Callable

from numba import njit

from ema_env import numba_cache  # noqa: F401  (its cache locator must exist before any function is decorated)
from ema_env.pipeline import InlinedCompiler, KernelCompiler

__all__ = ["JIT_OPTIONS", "compiled", "internal", "inlined", "model", "hot_loop"]

#: The options every compiled function of the package is built with.
JIT_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "fastmath": False}
_NO_WRAPPERS: dict[str, Any] = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}


def compiled(fn: Callable | None = None, **extra: Any) -> Any:
    """``numba.njit`` with `JIT_OPTIONS` (``extra``: further numba options, e.g. for a test)."""
    options = {**JIT_OPTIONS, **extra}
    return njit(**options) if fn is None else njit(**options)(fn)


def internal(fn: Callable) -> Any:
    """A compiled function for compiled callers only (no Python wrapper)."""
    return njit(**_NO_WRAPPERS, **JIT_OPTIONS)(fn)


def inlined(fn: Callable) -> Any:
    """A helper of compiled code: compiled once on its own, inlined by LLVM into its callers."""
    return njit(pipeline_class=InlinedCompiler, **_NO_WRAPPERS, **JIT_OPTIONS)(fn)


def model(fn: Callable) -> Any:
    """A function of the one-scenario model: compiled on its own, inlined by LLVM into the hot loops."""
    return inlined(fn)


def hot_loop(fn: Callable) -> Any:
    """A batch loop of the kernel: ``noalias``, interleaved, inlined by LLVM into its level's entry."""
    return njit(pipeline_class=KernelCompiler, **_NO_WRAPPERS, **JIT_OPTIONS)(fn)
