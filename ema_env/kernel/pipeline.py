"""The numba compiler pipeline of the batch kernel's hot loops: numba's own, with three code-generation
hints that apply to the functions compiled with it and to nothing else in the process.

1. ``noalias``: every array argument is marked as not aliasing the others, so LLVM vectorises the
   scenario loop without run-time overlap checks. The kernel passes distinct rows of distinct arrays.
2. Loop interleaving (``llvm.loop.interleave.count``): the vectorised scenario loop runs
   `INTERLEAVE_COUNT` independent groups of lanes per iteration. One RK4 step is a long chain of
   dependent operations (about 1200 instructions per group), more than the processor's reorder window,
   so without it the loop waits on latency rather than throughput.
3. ``prefer-vector-width``: on processors with AVX-512, 512-bit vectors (8 scenarios per instruction)
   instead of the 256 bits that LLVM prefers by default there.

Each hint is an LLVM attribute or loop annotation, not a process-wide LLVM option, and none changes the
arithmetic: every lane and the scalar remainder loop evaluate the same IEEE operations, so results stay
bit-identical whatever the batch size (tested). A numba without the ``noalias`` flag compiles without
it, and an llvmlite or LLVM that rejects a hint gets the module without the hints (with a warning).
"""

from __future__ import annotations

import warnings
from typing import Callable

from llvmlite import ir
from numba.core.compiler import Compiler, DefaultPassBuilder
from numba.core.compiler_machinery import LoweringPass, register_pass
from numba.core.typed_passes import AnnotateTypes

#: Independent groups of SIMD lanes per iteration of the vectorised scenario loop.
INTERLEAVE_COUNT = 2
#: Preferred SIMD width [bits] where the processor has it; LLVM ignores widths the target lacks.
PREFERRED_VECTOR_WIDTH_BITS = 512


def tune_ir_module(module: ir.Module) -> Callable[[], None]:
    """Add the interleave annotation to every loop of ``module``'s functions and the preferred vector
    width to each function; return a function that takes both back out.

    Numba lowers a function's blocks in the order of their bytecode offsets, so a branch to the same or
    an earlier block is a loop's back edge: that branch carries the loop's metadata.
    """
    tuned_functions: list[ir.Function] = []
    tuned_branches: list[ir.Instruction] = []
    attribute = f'"prefer-vector-width"="{PREFERRED_VECTOR_WIDTH_BITS}"'

    def undo() -> None:
        for function in tuned_functions:
            function.attributes.discard(attribute)
        for branch in tuned_branches:
            branch.metadata.pop("llvm.loop", None)

    count = ir.MetaDataString(module, "llvm.loop.interleave.count")
    hint = module.add_metadata([count, ir.Constant(ir.IntType(32), INTERLEAVE_COUNT)])
    n_loops = 0
    for function in module.functions:
        if function.is_declaration:
            continue
        set.add(function.attributes, attribute)        # llvmlite's add() accepts only enum attributes
        tuned_functions.append(function)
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


@register_pass(mutates_CFG=False, analysis_only=False)
class TuneKernelIR(LoweringPass):
    """Before native lowering: make the function's code library pass its IR modules through
    `tune_ir_module` on their way to LLVM."""

    _name = "ema_env_tune_kernel_ir"

    def __init__(self) -> None:
        LoweringPass.__init__(self)

    def run_pass(self, state) -> bool:
        if state.library is None:  # as NativeLowering creates it
            state.library = state.targetctx.codegen().create_library(state.func_id.func_qualname)
            state.library.enable_object_caching()
        library = state.library
        add_ir_module = library.add_ir_module

        def add_tuned_ir_module(module: ir.Module) -> None:
            undo = None
            try:
                undo = tune_ir_module(module)
                add_ir_module(module)          # parses and verifies the tuned IR; changes nothing if it fails
                return
            except Exception as exc:  # an llvmlite or LLVM that rejects a hint
                if undo is not None:
                    undo()
                warnings.warn(f"ema_env kernel: code-generation hints skipped ({exc!r}); the kernel runs "
                              "without them, slower but with the same results", RuntimeWarning, stacklevel=2)
            add_ir_module(module)              # an error that is not the hints' raises here again

        library.add_ir_module = add_tuned_ir_module
        return False  # numba's IR is unchanged


class KernelCompiler(Compiler):
    """Numba's nopython pipeline with the ``noalias`` flag and the `TuneKernelIR` pass."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if hasattr(type(self.state.flags), "noalias"):
            self.state.flags.noalias = True

    def define_pipelines(self):
        pipeline = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pipeline.add_pass_after(TuneKernelIR, AnnotateTypes)  # the last pass before native lowering
        pipeline.finalize()
        return [pipeline]
