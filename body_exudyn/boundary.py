"""The Exudyn <-> numba boundary of the body: one packed buffer and calls without conversions.

What crosses the boundary, per step (docs/body.md, Structure):

* the joint targets theta*_ij (Eq. 4) into the tree's jointPositionOffsetVector, once per step
  (the PD of Eq. 4 and the waist of Eqs. A6, 8 are the tree's built-in P/D control, exact at
  every RK stage); only when they changed;
* contact mode "stage": Exudyn calls the tree's force user function at each of the 4 RK stages
  with q and q̇ as Python lists and wants a list back; it returns the contact force J^T lambda
  (Eqs. A8, A9) of that stage;
* contact mode "step": no user function. J^T lambda of the step's start state (q_n, q̇_n) goes
  into the tree's jointForceVector once per step (held over the 4 stages), only when it changed;
* after the step, end_of_step on the new state (anchors released, outputs, checks).

Here every array the kernels read or write lives in one float64 buffer ``B`` (q, q̇, the contact
force F, the parameters S, the work array W, the geometry G, the last targets sent) and one int64
buffer ``I``; the compiled functions read Exudyn's lists and fill the lists handed to Exudyn
through the CPython C API, and are called with integer addresses through their compiled entry
points: no array is created and no dispatcher runs per call. If numba's compiled entry point is
not available (another numba), they are called through their dispatcher: slower, same results.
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
B_LAST = B_G + K.G_LEN      # the targets last sent to the tree's jointPositionOffsetVector (NaN: none)
B_FLAGS = B_LAST + NQ       # [0]: the force list handed to Exudyn is nonzero (stage), [1]: the same (step)
B_LEN = B_FLAGS + 2
I_LEN = 2 * NQ + 2 * K.NTIP


def views(B: np.ndarray) -> dict[str, np.ndarray]:
    """Named views of the packed buffer."""
    return {"q": B[B_Q:B_Q + NQ], "qt": B[B_QT:B_QT + NQ], "F": B[B_F:B_F + NQ], "S": B[B_S:B_S + K.S_LEN],
            "W": B[B_W:B_W + K.W_LEN], "G": B[B_G:B_G + K.G_LEN], "last": B[B_LAST:B_LAST + NQ],
            "flags": B[B_FLAGS:B_FLAGS + 2]}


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


@numba.njit(cache=True, inline="always")
def _contact_into(b, iarr, ab, pout, flag):
    """J^T lambda at b's q, q̇ into b[B_F] and, if it or the previous one was nonzero, into the list
    pout. Returns 1 if the list changed."""
    Rs, os_, axes, pos, vel, lam, J = K.work_views_at(ab + 8 * B_W)
    any_force = K.contact_generalized_force(b[B_Q:B_Q + NQ], b[B_QT:B_QT + NQ], iarr, b[B_G:B_G + K.G_LEN],
                                            b[B_S:B_S + K.S_LEN], Rs, os_, axes, pos, vel, lam, J,
                                            b[B_F:B_F + NQ], False)
    if any_force == 0 and b[B_FLAGS + flag] == 0.0:
        return 0            # zero before and now: the list already holds zeros
    for k in range(NQ):
        _list_set_float(pout, k, b[B_F + k])
    b[B_FLAGS + flag] = 1.0 if any_force else 0.0
    return 1


@numba.njit(cache=True)
def contact_from_lists(aq, aqt, ab, ai, aout):
    """Contact mode "stage": Eqs. A8, A9 at one RK stage, q, q̇ from Exudyn's lists, J^T lambda
    into the list returned to Exudyn."""
    b = numba.carray(as_voidptr(ab), (B_LEN,), np.float64)
    iarr = numba.carray(as_voidptr(ai), (I_LEN,), np.int64)
    pq, pqt = as_voidptr(aq), as_voidptr(aqt)
    for k in range(NQ):
        b[B_Q + k] = _list_get_float(pq, k)
        b[B_QT + k] = _list_get_float(pqt, k)
    _contact_into(b, iarr, ab, as_voidptr(aout), 0)
    return 0


@numba.njit(cache=True)
def pre_step_packed(ab, ai, aoffsets, aforce, hold):
    """Before a step, at its start state (b's q, q̇ = the end of the previous step): the targets
    S[S_QREF:] into the list ``aoffsets`` if they changed (bit 1 of the result), and with ``hold``
    (contact mode "step") J^T lambda of this state into the list ``aforce`` if it changed (bit 2)."""
    b = numba.carray(as_voidptr(ab), (B_LEN,), np.float64)
    iarr = numba.carray(as_voidptr(ai), (I_LEN,), np.int64)
    flags = 0
    changed = False
    for k in range(NQ):
        if b[B_S + K.S_QREF + k] != b[B_LAST + k]:     # NaN last: always sent once
            changed = True
    if changed:
        po = as_voidptr(aoffsets)
        for k in range(NQ):
            v = b[B_S + K.S_QREF + k]
            b[B_LAST + k] = v
            _list_set_float(po, k, v)
        flags |= 1
    if hold:
        if _contact_into(b, iarr, ab, as_voidptr(aforce), 1):
            flags |= 2
    return flags


@numba.njit(cache=True)
def end_of_step_packed(ab, ai, ay, ac):
    """K.end_of_step_v on the packed buffer (q, q̇ already copied into it); returns its status."""
    b = numba.carray(as_voidptr(ab), (B_LEN,), np.float64)
    iarr = numba.carray(as_voidptr(ai), (I_LEN,), np.int64)
    y = numba.carray(as_voidptr(ay), (K.Y_LEN,), np.float64)
    c = numba.carray(as_voidptr(ac), (K.NTIP,), np.int32)
    Rs, os_, axes, pos, vel, lam, J = K.work_views_at(ab + 8 * B_W)
    return K.end_of_step_v(b[B_Q:B_Q + NQ], b[B_QT:B_QT + NQ], iarr, b[B_G:B_G + K.G_LEN], b[B_S:B_S + K.S_LEN],
                           Rs, os_, axes, pos, vel, lam, J, y, c)


def _check(B: np.ndarray, I: np.ndarray) -> None:
    assert B.dtype == np.float64 and B.flags.c_contiguous and B.shape == (B_LEN,)
    assert I.dtype == np.int64 and I.flags.c_contiguous and I.shape == (I_LEN,)


def make_contact_function(B: np.ndarray, I: np.ndarray):
    """Exudyn's forceUserFunction(mbs, t, itemNumber, q, q_t) -> list: the contact force J^T lambda
    (Eqs. A8, A9) at this RK stage (contact mode "stage"), for the buffers B and I."""
    _check(B, I)
    ep = entry_point(contact_from_lists, "int64(intp, intp, intp, intp, intp)")
    out = [0.0] * NQ
    aB, aI, aO = B.ctypes.data, I.ctypes.data, id(out)
    Bf = B

    def uf(mbs, t, itemNumber, q, q_t):
        if type(q) is list and type(q_t) is list:  # what Exudyn 1.13 passes; anything else: the safe path
            ep(id(q), id(q_t), aB, aI, aO)
            return out
        Bf[B_Q:B_Q + NQ] = q
        Bf[B_QT:B_QT + NQ] = q_t
        K.contact_generalized_force_w(Bf[B_Q:B_Q + NQ], Bf[B_QT:B_QT + NQ], I, Bf[B_G:B_G + K.G_LEN],
                                      Bf[B_S:B_S + K.S_LEN], Bf[B_W:B_W + K.W_LEN], Bf[B_F:B_F + NQ])
        return Bf[B_F:B_F + NQ].tolist()
    uf._keep = (B, I, out)
    return uf


def make_pre_step(B: np.ndarray, I: np.ndarray, hold: bool):
    """(call, offsets, force): ``call()`` refreshes the lists ``offsets`` (the targets, for the
    tree's jointPositionOffsetVector) and, with ``hold``, ``force`` (J^T lambda of the step's
    start state, for jointForceVector) and returns which of them changed (bits 1, 2)."""
    _check(B, I)
    ep = entry_point(pre_step_packed, "int64(intp, intp, intp, intp, int64)")
    offsets, force = [0.0] * NQ, [0.0] * NQ
    args = (B.ctypes.data, I.ctypes.data, id(offsets), id(force), 1 if hold else 0)
    keep = (B, I, offsets, force)

    def pre(ep=ep, args=args, keep=keep):
        return ep(*args)
    return pre, offsets, force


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
