"""The Exudyn <-> numba boundary of the body: one packed buffer and calls without conversions.

Exudyn calls the tree's force user function at every RK stage with q and q̇ as Python lists and
wants a list back (pybind11). Converting those lists to arrays, dispatching a numba function and
converting its array back cost more than the kernel itself (docs/body.md, Performance). Here:

* every array the kernels read or write lives in one float64 buffer ``B`` (q, q̇, the force F,
  the parameters S, the work array W, the geometry G) and one int64 buffer ``I``;
* the force function reads Exudyn's lists and fills the list it returns through the CPython C
  API, inside a compiled function that it calls with integer addresses through the function's
  compiled entry point: no array is created, no dispatcher runs, the same kernel computes the
  same floating-point operations in the same order (bit-identical to a plain call);
* end_of_step is called the same way, with the addresses of B, I and the output arrays.

If numba's compiled entry point is not available (another numba), the functions are called
through their dispatcher: slower, same results.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from cosim.ccall import as_voidptr, entry_point

from . import kernels as K

NQ = K.NQ
# packed layout of B (float64)
B_Q = 0
B_QT = B_Q + NQ
B_F = B_QT + NQ
B_S = B_F + NQ
B_W = B_S + K.S_LEN
B_G = B_W + K.W_LEN
B_LEN = B_G + K.G_LEN
I_LEN = 2 * NQ + 2 * K.NTIP


def views(B: np.ndarray) -> dict[str, np.ndarray]:
    """Named views of the packed buffer."""
    return {"q": B[B_Q:B_Q + NQ], "qt": B[B_QT:B_QT + NQ], "F": B[B_F:B_F + NQ], "S": B[B_S:B_S + K.S_LEN],
            "W": B[B_W:B_W + K.W_LEN], "G": B[B_G:B_G + K.G_LEN]}


@intrinsic
def _list_get_float(typingctx, lst, idx):
    """float(lst[idx]) of a Python list of floats given as a PyObject* (a borrowed item)."""
    def codegen(context, builder, signature, args):
        pyapi = context.get_python_api(builder)
        item = pyapi.list_getitem(builder.bitcast(args[0], pyapi.pyobj), args[1])
        return pyapi.float_as_double(item)
    return types.float64(types.voidptr, types.intp), codegen


@intrinsic
def _list_set_float(typingctx, lst, idx, val):
    """lst[idx] = float(val) (PyList_SetItem takes the new float and releases the old item)."""
    def codegen(context, builder, signature, args):
        pyapi = context.get_python_api(builder)
        return pyapi.list_setitem(builder.bitcast(args[0], pyapi.pyobj), args[1], pyapi.float_from_double(args[2]))
    return types.int32(types.voidptr, types.intp, types.float64), codegen


@numba.njit(cache=True)
def force_from_lists(aq, aqt, ab, ai, aout):
    """Eqs. 4, A6, A8, A9 at one RK stage: q, q̇ from Exudyn's lists, the force into the list returned."""
    b = numba.carray(as_voidptr(ab), (B_LEN,), np.float64)
    iarr = numba.carray(as_voidptr(ai), (I_LEN,), np.int64)
    pq, pqt, pout = as_voidptr(aq), as_voidptr(aqt), as_voidptr(aout)
    for k in range(NQ):
        b[B_Q + k] = _list_get_float(pq, k)
        b[B_QT + k] = _list_get_float(pqt, k)
    K.joint_forces(b[B_Q:B_Q + NQ], b[B_QT:B_QT + NQ], iarr, b[B_G:B_G + K.G_LEN], b[B_S:B_S + K.S_LEN],
                   b[B_W:B_W + K.W_LEN], b[B_F:B_F + NQ])
    for k in range(NQ):
        _list_set_float(pout, k, b[B_F + k])
    return 0


@numba.njit(cache=True)
def end_of_step_packed(ab, ai, ay, ac):
    """K.end_of_step on the packed buffer (q, q̇ already copied into it); returns its status."""
    b = numba.carray(as_voidptr(ab), (B_LEN,), np.float64)
    iarr = numba.carray(as_voidptr(ai), (I_LEN,), np.int64)
    y = numba.carray(as_voidptr(ay), (K.Y_LEN,), np.float64)
    c = numba.carray(as_voidptr(ac), (K.NTIP,), np.int32)
    return K.end_of_step(b[B_Q:B_Q + NQ], b[B_QT:B_QT + NQ], iarr, b[B_G:B_G + K.G_LEN], b[B_S:B_S + K.S_LEN],
                         b[B_W:B_W + K.W_LEN], y, c)


def make_force_function(B: np.ndarray, I: np.ndarray):
    """Exudyn's forceUserFunction(mbs, t, itemNumber, q, q_t) -> list for the buffers B and I."""
    assert B.dtype == np.float64 and B.flags.c_contiguous and B.shape == (B_LEN,)
    assert I.dtype == np.int64 and I.flags.c_contiguous and I.shape == (I_LEN,)
    ep = entry_point(force_from_lists, "int64(intp, intp, intp, intp, intp)")
    out = [0.0] * NQ
    aB, aI, aO = B.ctypes.data, I.ctypes.data, id(out)
    F = B[B_F:B_F + NQ]
    view_q, view_qt = B[B_Q:B_Q + NQ], B[B_QT:B_QT + NQ]

    def uf(mbs, t, itemNumber, q, q_t):
        if type(q) is list and type(q_t) is list:  # what Exudyn 1.13 passes; anything else: the safe path
            ep(id(q), id(q_t), aB, aI, aO)
            return out
        view_q[:] = q
        view_qt[:] = q_t
        K.joint_forces(view_q, view_qt, I, B[B_G:B_G + K.G_LEN], B[B_S:B_S + K.S_LEN], B[B_W:B_W + K.W_LEN], F)
        return F.tolist()
    uf._keep = (B, I, out)
    return uf


def make_end_of_step(B: np.ndarray, I: np.ndarray, Y: np.ndarray, C: np.ndarray):
    """A zero-argument call of end_of_step on these buffers, returning its status (0 fine, 1 NaN, 2 fall,
    3 diverged)."""
    assert Y.dtype == np.float64 and Y.shape == (K.Y_LEN,) and C.dtype == np.int32 and C.shape == (K.NTIP,)
    ep = entry_point(end_of_step_packed, "int64(intp, intp, intp, intp)")
    args = (B.ctypes.data, I.ctypes.data, Y.ctypes.data, C.ctypes.data)
    keep = (B, I, Y, C)

    def eos(ep=ep, args=args, keep=keep):
        return ep(*args)
    return eos
