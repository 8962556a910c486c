"""One byte buffer holding every array of an engine, so that its compiled step takes a single argument.

A call from Python into compiled code pays for each argument: its type is looked up and an array is
unboxed into a native descriptor. With the ~20 arrays of an env step that cost about 1.2 µs, as much as
eight RK4 steps of the plant. An `Arena` lays the arrays out, 64-byte aligned, in one ``uint8`` buffer
and gives Python views on it that replace the original arrays; compiled code receives the buffer and
rebuilds the same views from a header of int64 fields (`view_1d` … `view_4d`), at a
few nanoseconds each: a view is built on the buffer's pointer with C strides and no owner, as
`numba.carray` does (numpy's ``view`` and ``reshape`` cost ~40 ns each in compiled code). Such a view is
valid while the buffer is alive, which holds within the call that received it.

Header: for slot s, ``HEADER_FIELDS`` int64 values at ``s * HEADER_FIELDS``: the byte offset, then the
shape padded with ones to four dimensions. The buffer holds data only; it is rebuilt, not pickled.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numba import types
from numba.core import cgutils, config
from numba.extending import intrinsic

from ema_env.jit import inlined

__all__ = ["Arena", "HEADER_FIELDS", "view_as", "view_1d", "view_2d", "view_3d", "view_4d"]

HEADER_FIELDS = 5
_ALIGN = 64
_MAX_DIMS = 4


class Arena:
    """The arrays ``arrays`` (C-contiguous copies of them, in this order) in one aligned byte buffer.

    ``views`` are the numpy views on the buffer, one per array, to be used in place of the originals.
    """

    def __init__(self, arrays: Sequence[np.ndarray]) -> None:
        header_bytes = _aligned(len(arrays) * HEADER_FIELDS * 8)
        offsets = []
        end = header_bytes
        for a in arrays:
            if a.ndim > _MAX_DIMS:
                raise ValueError(f"an arena holds arrays of at most {_MAX_DIMS} dimensions, got shape {a.shape}")
            offsets.append(end)
            end = _aligned(end + a.nbytes)
        raw = np.zeros(end + _ALIGN, dtype=np.uint8)
        shift = (-raw.ctypes.data) % _ALIGN
        self.buffer = raw[shift:shift + end]
        header = self.buffer[:len(arrays) * HEADER_FIELDS * 8].view(np.int64).reshape(len(arrays), HEADER_FIELDS)
        self.views: list[np.ndarray] = []
        for s, (a, offset) in enumerate(zip(arrays, offsets, strict=True)):
            header[s, 0] = offset
            header[s, 1:] = a.shape + (1,) * (_MAX_DIMS - a.ndim)
            view = self.buffer[offset:offset + a.nbytes].view(a.dtype).reshape(a.shape)
            view[...] = a
            self.views.append(view)


def _aligned(n_bytes: int) -> int:
    return -(-n_bytes // _ALIGN) * _ALIGN


@intrinsic
def _view_as(typingctx, buffer, offset, shape, dtype):
    if not (isinstance(buffer, types.Array) and buffer.dtype == types.uint8 and buffer.ndim == 1
            and buffer.layout == "C" and isinstance(offset, types.Integer) and isinstance(shape, types.UniTuple)
            and isinstance(shape.dtype, types.Integer) and isinstance(dtype, types.NumberClass)):
        return None
    array_type = types.Array(dtype.instance_type, len(shape), "C")

    def codegen(context, builder, signature, args):
        buf = context.make_array(signature.args[0])(context, builder, args[0])
        out = context.make_array(array_type)(context, builder)
        data = builder.bitcast(builder.gep(buf.data, [args[1]]), out.data.type)
        dims = [context.cast(builder, d, shape.dtype, types.intp) for d in cgutils.unpack_tuple(builder, args[2])]
        itemsize = context.get_abi_sizeof(context.get_data_type(array_type.dtype))
        strides = []
        stride = context.get_constant(types.intp, itemsize)
        for d in reversed(dims):
            strides.insert(0, stride)
            stride = builder.mul(stride, d)
        context.populate_array(out, data=data, shape=dims, strides=strides,
                               itemsize=context.get_constant(types.intp, itemsize), meminfo=None)
        return out._getvalue()

    return array_type(buffer, offset, shape, dtype), codegen


if config.DISABLE_JIT:  # run by the interpreter (NUMBA_DISABLE_JIT=1)
    def view_as(buffer, offset, shape, dtype):
        """The C-contiguous ``dtype`` array of ``shape`` at byte ``offset`` of ``buffer``."""
        n_bytes = int(np.prod(shape)) * np.dtype(dtype).itemsize
        return buffer[offset:offset + n_bytes].view(dtype).reshape(shape)
else:
    view_as = _view_as
    view_as.__doc__ = ("The C-contiguous ``dtype`` array of ``shape`` at byte ``offset`` of ``buffer``, without "
                       "an owner (compiled code only).")


@inlined
def _field(buffer, slot, k):
    return view_as(buffer, 0, ((slot + 1) * HEADER_FIELDS,), np.int64)[slot * HEADER_FIELDS + k]


@inlined
def view_1d(buffer, slot, dtype):
    """Slot ``slot`` of ``buffer`` as a 1-D ``dtype`` array (compiled code; ``dtype`` a numpy scalar type)."""
    return view_as(buffer, _field(buffer, slot, 0), (_field(buffer, slot, 1),), dtype)


@inlined
def view_2d(buffer, slot, dtype):
    """Slot ``slot`` of ``buffer`` as a 2-D ``dtype`` array."""
    return view_as(buffer, _field(buffer, slot, 0), (_field(buffer, slot, 1), _field(buffer, slot, 2)), dtype)


@inlined
def view_3d(buffer, slot, dtype):
    """Slot ``slot`` of ``buffer`` as a 3-D ``dtype`` array."""
    return view_as(buffer, _field(buffer, slot, 0), (_field(buffer, slot, 1), _field(buffer, slot, 2),
                                                      _field(buffer, slot, 3)), dtype)


@inlined
def view_4d(buffer, slot, dtype):
    """Slot ``slot`` of ``buffer`` as a 4-D ``dtype`` array."""
    return view_as(buffer, _field(buffer, slot, 0), (_field(buffer, slot, 1), _field(buffer, slot, 2),
                                                      _field(buffer, slot, 3), _field(buffer, slot, 4)), dtype)
