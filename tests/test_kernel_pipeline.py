"""The kernel's compiler pipelines: their code-generation hints reach LLVM and leave the arithmetic alone,
the real batch loop is vectorised with them; and the kernel's owner-less array aliases."""

import os
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from llvmlite import ir
from numba import njit

from ema_env.kernel.views import unowned
from ema_env.pipeline import (
    INTERLEAVE_COUNT,
    PREFERRED_VECTOR_WIDTH_BITS,
    InlinedCompiler,
    KernelCompiler,
    inline_ir_module,
    tune_ir_module,
)


def _loop_module() -> ir.Module:
    """A function with one counted loop (entry → loop ↔ loop → exit), as numba lowers it."""
    module = ir.Module("m")
    i64 = ir.IntType(64)
    fn = ir.Function(module, ir.FunctionType(i64, [i64]), "count")
    entry, loop, done = fn.append_basic_block("entry"), fn.append_basic_block("loop"), fn.append_basic_block("exit")
    b = ir.IRBuilder(entry)
    b.branch(loop)
    b.position_at_end(loop)
    k = b.phi(i64)
    k.add_incoming(ir.Constant(i64, 0), entry)
    k1 = b.add(k, ir.Constant(i64, 1))
    k.add_incoming(k1, loop)
    b.cbranch(b.icmp_signed("<", k1, fn.args[0]), loop, done)
    b.position_at_end(done)
    b.ret(k1)
    return module


def test_tune_ir_module_marks_back_edges_vector_width_and_inlining():
    module = _loop_module()
    tune_ir_module(module)
    text = str(module)
    assert f'"prefer-vector-width"="{PREFERRED_VECTOR_WIDTH_BITS}"' in text
    assert "alwaysinline" in text
    assert f'!{{ !"llvm.loop.interleave.count", i32 {INTERLEAVE_COUNT} }}' in text
    lines = text.splitlines()
    # only the loop's back edge carries the loop ID, not the entry's forward branch
    assert sum("!llvm.loop" in line for line in lines if line.strip().startswith("br ")) == 1
    assert "!llvm.loop" in next(line for line in lines if "br i1" in line)
    # the loop ID is self-referential, as LLVM requires, and the module still parses and verifies
    loop_id = next(line for line in lines if line.startswith("!") and "!ema_env.loop" not in line
                   and '"llvm.loop' not in line and ", !" in line)
    name = loop_id.split(" = ")[0]
    assert loop_id.split(" = ")[1].startswith(f"!{{ {name},")
    import llvmlite.binding as llvm
    llvm.parse_assembly(text).verify()


@njit(pipeline_class=KernelCompiler)
def _scaled_sum(a, b, out):
    for i in range(a.shape[0]):
        out[i] = a[i] * 1.5 + b[i] / 3.0


def test_kernel_compiler_compiles_the_hints_and_the_same_arithmetic():
    rng = np.random.default_rng(0)
    for n in (1, 7, 16, 37, 1000):
        a, b, out = rng.normal(size=n), rng.normal(size=n), np.empty(n)
        _scaled_sum(a, b, out)
        assert np.array_equal(out, a * 1.5 + b / 3.0)          # bit for bit, every lane and the remainder
    llvm_ir = _scaled_sum.inspect_llvm(_scaled_sum.signatures[0])
    assert f'"prefer-vector-width"="{PREFERRED_VECTOR_WIDTH_BITS}"' in llvm_ir


def test_inline_ir_module_marks_functions_and_undoes_it():
    module = _loop_module()
    undo = inline_ir_module(module)
    assert "alwaysinline" in str(module)
    undo()
    assert "alwaysinline" not in str(module)


@njit(pipeline_class=InlinedCompiler)
def _half(x):
    return 0.5 * x


@njit
def _plain_half(x):
    return 0.5 * x


def test_inlined_compiler_marks_its_functions_alwaysinline():
    assert _half(3.0) == _plain_half(3.0) == 1.5
    assert "alwaysinline" in _half.inspect_llvm(_half.signatures[0])
    assert "alwaysinline" not in _plain_half.inspect_llvm(_plain_half.signatures[0])


_KERNEL_IR = textwrap.dedent("""
    import re, sys
    import numpy as np
    import ema_env
    from ema_env.kernel import batch
    from ema_env.simulator import BatchPlant
    plant = BatchPlant("full", ema_env.EMAParams.paper(), [[] for _ in range(4)], 20.0, 1e-4)
    zeros = np.zeros((2, 4))
    plant.advance_t(zeros, zeros, zeros, 1)
    ir = batch.advance_full.inspect_llvm(batch.advance_full.signatures[0])
    widths = sorted({int(w) for w in re.findall(r"<(\\d+) x double>", ir)})
    print(len(re.findall(r"<\\d+ x double>", ir)), widths, ir.count('"llvm.loop.isvectorized"'),
          ir.count('"llvm.loop.interleave.count"'), "noalias" in ir)
""")


def test_the_batch_loop_of_the_real_kernel_is_vectorised(tmp_path):
    """The full level's entry, compiled afresh (numba shows no IR of cached code), holds the scenario loop
    vectorised over doubles, with the vectoriser's and the interleave hint's loop metadata, and noalias
    arguments."""
    env = {**os.environ, "EMA_ENV_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", _KERNEL_IR], env=env, capture_output=True, text=True, timeout=300,
                         check=True).stdout.split("\n")[-2]
    m = re.fullmatch(r"(\d+) \[([\d, ]*)\] (\d+) (\d+) (True|False)", out)
    assert m, out
    n_vector_ops, widths, vectorised, interleaved, noalias = m.groups()
    assert int(n_vector_ops) > 500                        # the RK4 step itself, not a stray vector move
    assert min(int(w) for w in widths.split(",")) >= 2
    assert int(vectorised) >= 1 and int(interleaved) >= 1
    assert noalias == "True"


@njit
def _write_through_unowned_rows(a, row, value):
    alias = unowned(a)
    view = alias[row]
    view[:] = value
    return view.shape[0], view.strides[0], alias.shape == a.shape


def test_unowned_alias_is_its_array():
    a = np.zeros((5, 7))
    assert _write_through_unowned_rows(a, 3, 2.5) == (7, 8, True)
    expected = np.zeros((5, 7))
    expected[3] = 2.5
    assert np.array_equal(a, expected)               # writes land in the array's row, nowhere else
    b = np.zeros((6, 4))[:, ::2]                     # strided arrays keep their strides
    assert _write_through_unowned_rows(b, 1, 1.0)[:2] == (2, 16) and b[1].sum() == 2.0


def test_a_hint_that_llvm_rejects_is_taken_back_with_a_warning(monkeypatch):
    """If a future llvmlite/LLVM rejects the tuned IR, the function compiles without the hints."""
    import ema_env.pipeline as pipeline

    def broken_tune(module):
        functions = [f for f in module.functions if not f.is_declaration]
        for f in functions:
            set.add(f.attributes, "not-an-llvm-attribute")        # makes the module text unparsable
        return lambda: [f.attributes.discard("not-an-llvm-attribute") for f in functions]

    monkeypatch.setattr(pipeline, "tune_ir_module", broken_tune)

    @njit(pipeline_class=KernelCompiler)
    def twice(a):
        return 2.0 * a

    with pytest.warns(RuntimeWarning, match="code-generation hints skipped"):
        assert twice(1.5) == 3.0


def test_a_numba_without_noalias_is_warned_about():
    code = ("import warnings; warnings.simplefilter('error')\n"
            "from numba.core.compiler import Flags\n"
            "del Flags.noalias\n"
            "import ema_env.pipeline\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode != 0 and "has no 'noalias' compiler flag" in done.stderr
