"""The numba compiler pipelines of the kernel: numba's own, with LLVM hints that apply to the functions
compiled with them and to nothing else in the process.

- `InlinedCompiler` (the one-scenario model): each function it compiles is marked ``alwaysinline``, so
  that LLVM inlines it wherever it is linked in. The hot loops must contain no call for LLVM to vectorise
  them, and the model is too large for LLVM's inlining threshold.
- `KernelCompiler` (the batch loops), in addition:

  1. ``noalias``: every array argument is marked as not aliasing the others, so LLVM vectorises the
     scenario loop without run-time overlap checks. The kernel passes distinct rows of distinct arrays.
  2. Loop interleaving (``llvm.loop.interleave.count``): the vectorised scenario loop runs
     `INTERLEAVE_COUNT` independent groups of lanes per iteration. One RK4 step is a long chain of
     dependent operations (about 1200 instructions per group), more than the processor's reorder
     window, so without it the loop waits on latency rather than throughput (1.4-2× at 1024 scenarios).
  3. ``prefer-vector-width``: on processors with AVX-512, 512-bit vectors (8 scenarios per instruction)
     instead of the 256 bits LLVM prefers there by default: 1.2-1.3× at 1024 scenarios on the
     benchmark machine, at no compile cost; LLVM ignores it where the processor lacks the width.

Each hint is an LLVM attribute or loop annotation, not a process-wide LLVM option, and none changes the
arithmetic: every lane and the scalar remainder loop evaluate the same IEEE operations, so results stay
bit-identical whatever the batch size (tested). A numba without the ``noalias`` flag compiles without
it (with a warning: the batch kernel is then slower), and an llvmlite or LLVM that rejects a hint gets
the module without the hints (with a warning).
"""

from __future__ import annotations

import warnings
from typing import Callable

from llvmlite import ir
from numba.core.compiler import Compiler, DefaultPassBuilder, Flags
from numba.core.compiler_machinery import LoweringPass, register_pass
from numba.core.typed_passes import AnnotateTypes

__all__ = ["INTERLEAVE_COUNT", "PREFERRED_VECTOR_WIDTH_BITS", "HAS_NOALIAS", "InlinedCompiler", "KernelCompiler",
           "inline_ir_module", "tune_ir_module"]

#: Independent groups of SIMD lanes per iteration of the vectorised scenario loop.
INTERLEAVE_COUNT = 2
#: Preferred SIMD width [bits] where the processor has it.
PREFERRED_VECTOR_WIDTH_BITS = 512
#: Whether the numba in use has the ``noalias`` compiler flag.
HAS_NOALIAS = hasattr(Flags, "noalias")
_ALWAYS_INLINE = "alwaysinline"


def _defined(module: ir.Module) -> list[ir.Function]:
    return [f for f in module.functions if not f.is_declaration]


def inline_ir_module(module: ir.Module) -> Callable[[], None]:
    """Mark every function defined in ``module`` ``alwaysinline``; return a function that undoes it."""
    functions = [f for f in _defined(module) if "noinline" not in f.attributes]
    for function in functions:
        function.attributes.add(_ALWAYS_INLINE)
    return lambda: [f.attributes.discard(_ALWAYS_INLINE) for f in functions]


def tune_ir_module(module: ir.Module) -> Callable[[], None]:
    """Mark ``module``'s functions ``alwaysinline`` and with the preferred vector width, and add the
    interleave annotation to every loop of them; return a function that takes it all back out.

    Numba lowers a function's blocks in the order of their bytecode offsets, so a branch to the same or
    an earlier block is a loop's back edge: that branch carries the loop's metadata.
    """
    undo_inline = inline_ir_module(module)
    tuned_branches: list[ir.Instruction] = []
    width = f'"prefer-vector-width"="{PREFERRED_VECTOR_WIDTH_BITS}"'
    functions = _defined(module)
    for function in functions:
        set.add(function.attributes, width)        # llvmlite's add() accepts only enum attributes

    def undo() -> None:
        undo_inline()
        for function in functions:
            function.attributes.discard(width)
        for branch in tuned_branches:
            branch.metadata.pop("llvm.loop", None)

    count = ir.MetaDataString(module, "llvm.loop.interleave.count")
    hint = module.add_metadata([count, ir.Constant(ir.IntType(32), INTERLEAVE_COUNT)])
    n_loops = 0
    for function in functions:
        order = {block.name: k for k, block in enumerate(function.blocks)}
        for k, block in enumerate(function.blocks):
            branch = block.terminator
            if not isinstance(branch, (ir.Branch, ir.ConditionalBranch)):
                continue
            if not any(isinstance(t, ir.Block) and order.get(t.name, k + 1) <= k for t in branch.operands):
                continue
            # a loop ID is a distinct node whose first operand is itself
            loop_id = module.add_metadata([hint, ir.MetaDataString(module, f"ema_env.loop.{n_loops}")])
            loop_id.operands = (loop_id, hint)
            branch.set_metadata("llvm.loop", loop_id)
            tuned_branches.append(branch)
            n_loops += 1
    return undo


def _hook_pass(name: str, transform_name: str) -> type[LoweringPass]:
    """A lowering pass that makes the function's code library pass its IR modules through the module
    function ``transform_name`` (looked up at compile time) on their way to LLVM."""

    class HookIR(LoweringPass):
        _name = name

        def __init__(self) -> None:
            LoweringPass.__init__(self)

        def run_pass(self, state) -> bool:
            if state.library is None:  # as NativeLowering creates it
                state.library = state.targetctx.codegen().create_library(state.func_id.func_qualname)
                state.library.enable_object_caching()
            library = state.library
            add_ir_module = library.add_ir_module

            def add_hinted_ir_module(module: ir.Module) -> None:
                undo = None
                try:
                    undo = globals()[transform_name](module)
                    add_ir_module(module)      # parses and verifies the hinted IR; changes nothing if it fails
                    return
                except Exception as exc:  # an llvmlite or LLVM that rejects a hint
                    if undo is not None:
                        undo()
                    warnings.warn(f"ema_env kernel: code-generation hints skipped ({exc!r}); the kernel runs "
                                  "without them, slower but with the same results", RuntimeWarning, stacklevel=2)
                add_ir_module(module)          # an error that is not the hints' raises here again

            library.add_ir_module = add_hinted_ir_module
            return False  # numba's IR is unchanged

    HookIR.__name__ = HookIR.__qualname__ = name
    return register_pass(mutates_CFG=False, analysis_only=False)(HookIR)


InlineModelIR = _hook_pass("ema_env_inline_model_ir", "inline_ir_module")
TuneKernelIR = _hook_pass("ema_env_tune_kernel_ir", "tune_ir_module")


class InlinedCompiler(Compiler):
    """Numba's nopython pipeline; the functions it compiles are ``alwaysinline`` for LLVM."""

    _hook: type[LoweringPass] = InlineModelIR

    def define_pipelines(self):
        pipeline = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pipeline.add_pass_after(self._hook, AnnotateTypes)  # the last pass before native lowering
        pipeline.finalize()
        return [pipeline]


class KernelCompiler(InlinedCompiler):
    """`InlinedCompiler` with the ``noalias`` flag and the loop-interleave annotation."""

    _hook = TuneKernelIR

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if HAS_NOALIAS:
            self.state.flags.noalias = True


if not HAS_NOALIAS:
    warnings.warn("ema_env kernel: this numba has no 'noalias' compiler flag; the batch kernel compiles "
                  "without it and runs its SIMD loops with run-time overlap checks (slower, same results)",
                  RuntimeWarning, stacklevel=1)
