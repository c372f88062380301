"""numpy bit generators called from compiled code through their C interface, by address.

Every :class:`numpy.random.BitGenerator` exposes ``ctypes.next_double`` (a C function
``double (*)(void *state)``) and ``ctypes.state_address`` (the state it advances): the function
``Generator.random`` calls for each double, on the same state. :func:`next_double` calls that
function from a kernel, given both as plain integers, through an indirect call: no address is
baked into the machine code, so kernels using it keep ``cache=True`` (a cached kernel is reused
by later processes, whose generators live elsewhere), and every env may have its own
BitGenerator type (PCG64, Philox, MT19937, ...). A draw advances the generator's own state in
memory, so the Python object sees it (its ``state``, later ``random()`` calls).

The addresses are valid while the BitGenerator object lives: hold a reference to it beside
them, and take them again from the object after unpickling or copying (:func:`addresses`).
numpy's ``bit_generator.lock`` is not taken: a generator must not be drawn from by two threads
at once.
"""

from __future__ import annotations

import ctypes

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["addresses", "next_double"]


def addresses(rng: np.random.Generator) -> tuple[int, int]:
    """``(next_double, state)``: the C function and state addresses of ``rng``'s bit generator
    (valid while ``rng.bit_generator`` lives)."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"expected a numpy.random.Generator, got {type(rng).__name__}")
    c = rng.bit_generator.ctypes
    return ctypes.cast(c.next_double, ctypes.c_void_p).value, int(c.state_address)


@intrinsic
def next_double(typingctx, function, state):
    """The next double in [0, 1) of a bit generator: ``(*function)(state)``, both int64
    addresses (see :func:`addresses`); the same number ``Generator.random()`` would give."""
    if not (isinstance(function, types.Integer) and isinstance(state, types.Integer)):
        return None
    sig = types.float64(function, state)

    def codegen(context, builder, signature, args):
        void_p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.DoubleType(), [void_p])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [builder.inttoptr(args[1], void_p)])

    return sig, codegen
