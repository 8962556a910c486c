"""Owner-less aliases of the kernel's arrays, so that its row views carry no reference counting.

``a[j]`` in compiled code takes a reference on ``a``'s memory (an atomic increment and, later, decrement).
The kernel builds 91 row views per call and hands them to its hot loop; their reference counting cost
about 1.4 µs a call, as much as eight RK4 steps of one scenario. `unowned` returns the same array without
its owner (as `numba.carray` builds an array on a raw pointer), so the views taken from it count nothing.
It is valid only while the original array is alive, which the kernel guarantees: the alias and its views
live within the call that received the array.
"""

from numba import types
from numba.core import config
from numba.extending import intrinsic


@intrinsic
def _unowned(typingctx, array):
    if not isinstance(array, types.Array):
        return None

    def codegen(context, builder, signature, args):
        alias = context.make_array(signature.args[0])(context, builder, args[0])
        alias.meminfo = context.get_constant_null(types.MemInfoPointer(types.voidptr))
        alias.parent = context.get_constant_null(types.pyobject)
        return alias._getvalue()

    return array(array), codegen


if config.DISABLE_JIT:  # the kernel run by the interpreter (NUMBA_DISABLE_JIT=1)
    def unowned(array):
        """``array`` itself."""
        return array
else:
    unowned = _unowned
    unowned.__doc__ = "``array`` without its owner: same data, shape and strides (compiled code only)."

__all__ = ["unowned"]
