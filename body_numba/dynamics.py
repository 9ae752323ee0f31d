"""The compiled twin's dynamics: one RK4 step of the body's tree in one compiled call.

Same tree as body_exudyn (geometry and inertias from body_exudyn.tree.TreeData), same forces
(body_exudyn.kernels), same RK4 arrangement and step size as Exudyn's RK44; what differs is how
q̈ is obtained at a stage: here M(q) q̈ = -(C - f_hold - f_PD - f_stage) with

* C (Coriolis, centrifugal, gravity) by the recursive Newton-Euler algorithm and M by the
  composite-rigid-body algorithm, with spatial vectors in world axes about this stage's
  front-body COM (the numbers stay small when the robot has walked metres from the world origin),
  reusing the frames of ``kernels.frames``; gravity is the base acceleration -g, as in Exudyn's tree;
* the applied forces in Exudyn's order (CObjectKinematicTree): the left-hand side C, minus the
  held force (jointForceVector: J^T lambda of the step's start state in contact mode "step", 0 in
  "stage"), minus P (u_o - q), minus D (0 - q̇) (Eq. 4 / Eq. A6, ``kernels.pd_force``), minus, in
  mode "stage", the contact force J^T lambda of this stage (``kernels.contact_generalized_force``,
  Exudyn's force user function);
* the solve: M = L^T L, Featherstone's factorisation with the tree's branch-induced sparsity
  (RBDA Sec. 6.5), unrolled for this parent array (_ltl_tree.py, committed output of gen_ltl.py).

Exudyn composes 6x6 Pluecker transforms link by link in link coordinates and solves with Eigen's
PartialPivLU; so the two agree to round-off per stage, not bit for bit (docs/body.md, The twin).
"""
from __future__ import annotations


import numba
import numpy as np

from body_exudyn import kernels as K
from body_exudyn.tree import NQ, TreeData
from cosim.ccall import as_voidptr

from ._ltl_tree import PARENT as LTL_PARENT, ltl_solve_tree

B_S = 45  # offset of S in body_exudyn.boundary's B (checked in unit.py)

# ---- layout of the twin's float64 work array TW ---------------------------------------
_T_S = 0                      # 15 x 6 motion subspaces (angular, linear), world axes
_T_V = _T_S + 6 * NQ          # 15 x 6 link spatial velocities
_T_A = _T_V + 6 * NQ          # 15 x 6 velocity-product + gravity accelerations
_T_F = _T_A + 6 * NQ          # 15 x 6 spatial forces (RNEA backward pass)
_T_IC = _T_F + 6 * NQ         # 15 x 10 composite inertias (m, h = m c (3), Ibar xx yy zz xy xz yz)
_T_M = _T_IC + 10 * NQ        # 15 x 15 mass matrix, then its factor (lower part)
_T_Q = _T_M + NQ * NQ         # 15 contact force of this stage (mode "stage")
_T_RHS = _T_Q + NQ            # 15 rhs, solved in place -> qdd
_T_KQ = _T_RHS + NQ           # 4 x 15 stage derivatives of q
_T_KV = _T_KQ + 4 * NQ        # 4 x 15 stage derivatives of v
_T_QS = _T_KV + 4 * NQ        # 15 stage q
_T_VS = _T_QS + NQ            # 15 stage v
_T_HOLD = _T_VS + NQ          # 15 held contact force (mode "step"; Exudyn's jointForceVector)
TW_LEN = _T_HOLD + NQ

# ---- layout of the constant model array D ------------------------------------------------
_D_MASS = 0                   # 15 masses
_D_COM = _D_MASS + NQ         # 15 x 3 COM in link frame
_D_IN = _D_COM + 3 * NQ       # 15 x 3 x 3 inertia about the COM, link frame
_D_G = _D_IN + 9 * NQ         # 3 gravity vector
D_LEN = _D_G + 3

# ---- the packed buffer T of one twin: state, geometry, model, work arrays ------------------
T_X = 0                       # [q (15), q̇ (15)]
T_G = T_X + 2 * NQ
T_D = T_G + K.G_LEN
T_W = T_D + D_LEN
T_TW = T_W + K.W_LEN
T_LEN = T_TW + TW_LEN
I_LEN = 2 * NQ + 2 * K.NTIP


def model_array(td: TreeData) -> np.ndarray:
    """The tree's mass properties and gravity packed for the kernels (from TreeData)."""
    D = np.zeros(D_LEN)
    D[_D_MASS:_D_MASS + NQ] = td.mass
    D[_D_COM:_D_COM + 3 * NQ] = td.com.ravel()
    D[_D_IN:_D_IN + 9 * NQ] = td.inertia.ravel()
    D[_D_G:_D_G + 3] = td.gvec
    return D


@numba.njit(cache=True, inline="always")
def _f64(a, off, shape):
    return numba.carray(as_voidptr(a + 8 * off), shape, np.float64)


@numba.njit(cache=True, inline="always")
def _inertia_mul(Ic, k, w0, w1, w2, v0, v1, v2):
    """Spatial inertia (m, h, Ibar) of row k times the motion vector (w, v): (Ibar w + h x v, m v - h x w)."""
    m = Ic[k, 0]
    h0 = Ic[k, 1]
    h1 = Ic[k, 2]
    h2 = Ic[k, 3]
    n0 = Ic[k, 4] * w0 + Ic[k, 7] * w1 + Ic[k, 8] * w2 + (h1 * v2 - h2 * v1)
    n1 = Ic[k, 7] * w0 + Ic[k, 5] * w1 + Ic[k, 9] * w2 + (h2 * v0 - h0 * v2)
    n2 = Ic[k, 8] * w0 + Ic[k, 9] * w1 + Ic[k, 6] * w2 + (h0 * v1 - h1 * v0)
    f0 = m * v0 - (h1 * w2 - h2 * w1)
    f1 = m * v1 - (h2 * w0 - h0 * w2)
    f2 = m * v2 - (h0 * w1 - h1 * w0)
    return n0, n1, n2, f0, f1, f2



@numba.njit(cache=True)
def dynamics(q, qt, I, G, S, D, hold, Rs, os_, axes, pos, vel, lam, J, Sm, V, A, F, Ic, M, Q, H, rhs):
    """q̈ at (q, q̇) into rhs. Returns 0, or 1 if M is not positive definite.

    ``hold`` 0 (contact mode "stage"): the contact force J^T lambda of this (q, q̇), anchor rule
    applied here, into Q; 1 ("step"): the held force H (computed by :func:`step_packed` at the
    step's start). The array arguments after ``hold`` are work views."""
    K.frames(q, I, G, Rs, os_, axes)
    if hold == 0:
        K.contact_generalized_force(q, qt, I, G, S, Rs, os_, axes, pos, vel, lam, J, Q, True)
    # reference point: the front-body origin (link 5) of this stage; an inertial frame with its
    # origin there at this instant
    p0x = os_[5, 0]
    p0y = os_[5, 1]
    p0z = os_[5, 2]
    gx = D[_D_G]
    gy = D[_D_G + 1]
    gz = D[_D_G + 2]
    # ---- forward pass: motion subspaces, velocities, bias accelerations, link inertias, forces
    for k in range(NQ):
        jt = I[k]
        p = I[NQ + k]
        ax0 = axes[k, 0]
        ax1 = axes[k, 1]
        ax2 = axes[k, 2]
        if jt < 3:
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = ax0
            s4 = ax1
            s5 = ax2
        else:
            rx = os_[k, 0] - p0x
            ry = os_[k, 1] - p0y
            rz = os_[k, 2] - p0z
            s0 = ax0
            s1 = ax1
            s2 = ax2
            s3 = ry * ax2 - rz * ax1
            s4 = rz * ax0 - rx * ax2
            s5 = rx * ax1 - ry * ax0
        Sm[k, 0] = s0
        Sm[k, 1] = s1
        Sm[k, 2] = s2
        Sm[k, 3] = s3
        Sm[k, 4] = s4
        Sm[k, 5] = s5
        qd = qt[k]
        if p < 0:
            w0 = s0 * qd
            w1 = s1 * qd
            w2 = s2 * qd
            v0 = s3 * qd
            v1 = s4 * qd
            v2 = s5 * qd
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            a3 = -gx
            a4 = -gy
            a5 = -gz
        else:
            w0 = V[p, 0] + s0 * qd
            w1 = V[p, 1] + s1 * qd
            w2 = V[p, 2] + s2 * qd
            v0 = V[p, 3] + s3 * qd
            v1 = V[p, 4] + s4 * qd
            v2 = V[p, 5] + s5 * qd
            a0 = A[p, 0]
            a1 = A[p, 1]
            a2 = A[p, 2]
            a3 = A[p, 3]
            a4 = A[p, 4]
            a5 = A[p, 5]
        # + (V_k x S_k) qd  (derivative of the world-axes motion subspace)
        a0 += (w1 * s2 - w2 * s1) * qd
        a1 += (w2 * s0 - w0 * s2) * qd
        a2 += (w0 * s1 - w1 * s0) * qd
        a3 += ((w1 * s5 - w2 * s4) + (v1 * s2 - v2 * s1)) * qd
        a4 += ((w2 * s3 - w0 * s5) + (v2 * s0 - v0 * s2)) * qd
        a5 += ((w0 * s4 - w1 * s3) + (v0 * s1 - v1 * s0)) * qd
        V[k, 0] = w0
        V[k, 1] = w1
        V[k, 2] = w2
        V[k, 3] = v0
        V[k, 4] = v1
        V[k, 5] = v2
        A[k, 0] = a0
        A[k, 1] = a1
        A[k, 2] = a2
        A[k, 3] = a3
        A[k, 4] = a4
        A[k, 5] = a5
        m = D[_D_MASS + k]
        if m > 0.0:
            # world COM relative to the reference point, world inertia about the COM
            cl0 = D[_D_COM + 3 * k]
            cl1 = D[_D_COM + 3 * k + 1]
            cl2 = D[_D_COM + 3 * k + 2]
            c0 = os_[k, 0] - p0x + (Rs[k, 0, 0] * cl0 + Rs[k, 0, 1] * cl1 + Rs[k, 0, 2] * cl2)
            c1 = os_[k, 1] - p0y + (Rs[k, 1, 0] * cl0 + Rs[k, 1, 1] * cl1 + Rs[k, 1, 2] * cl2)
            c2 = os_[k, 2] - p0z + (Rs[k, 2, 0] * cl0 + Rs[k, 2, 1] * cl1 + Rs[k, 2, 2] * cl2)
            # Iw = R Il R^T
            b = _D_IN + 9 * k
            t00 = Rs[k, 0, 0] * D[b] + Rs[k, 0, 1] * D[b + 3] + Rs[k, 0, 2] * D[b + 6]
            t01 = Rs[k, 0, 0] * D[b + 1] + Rs[k, 0, 1] * D[b + 4] + Rs[k, 0, 2] * D[b + 7]
            t02 = Rs[k, 0, 0] * D[b + 2] + Rs[k, 0, 1] * D[b + 5] + Rs[k, 0, 2] * D[b + 8]
            t10 = Rs[k, 1, 0] * D[b] + Rs[k, 1, 1] * D[b + 3] + Rs[k, 1, 2] * D[b + 6]
            t11 = Rs[k, 1, 0] * D[b + 1] + Rs[k, 1, 1] * D[b + 4] + Rs[k, 1, 2] * D[b + 7]
            t12 = Rs[k, 1, 0] * D[b + 2] + Rs[k, 1, 1] * D[b + 5] + Rs[k, 1, 2] * D[b + 8]
            t20 = Rs[k, 2, 0] * D[b] + Rs[k, 2, 1] * D[b + 3] + Rs[k, 2, 2] * D[b + 6]
            t21 = Rs[k, 2, 0] * D[b + 1] + Rs[k, 2, 1] * D[b + 4] + Rs[k, 2, 2] * D[b + 7]
            t22 = Rs[k, 2, 0] * D[b + 2] + Rs[k, 2, 1] * D[b + 5] + Rs[k, 2, 2] * D[b + 8]
            ixx = t00 * Rs[k, 0, 0] + t01 * Rs[k, 0, 1] + t02 * Rs[k, 0, 2]
            iyy = t10 * Rs[k, 1, 0] + t11 * Rs[k, 1, 1] + t12 * Rs[k, 1, 2]
            izz = t20 * Rs[k, 2, 0] + t21 * Rs[k, 2, 1] + t22 * Rs[k, 2, 2]
            ixy = t00 * Rs[k, 1, 0] + t01 * Rs[k, 1, 1] + t02 * Rs[k, 1, 2]
            ixz = t00 * Rs[k, 2, 0] + t01 * Rs[k, 2, 1] + t02 * Rs[k, 2, 2]
            iyz = t10 * Rs[k, 2, 0] + t11 * Rs[k, 2, 1] + t12 * Rs[k, 2, 2]
            # Ibar = Iw + m (|c|^2 1 - c c^T), h = m c
            Ic[k, 0] = m
            Ic[k, 1] = m * c0
            Ic[k, 2] = m * c1
            Ic[k, 3] = m * c2
            Ic[k, 4] = ixx + m * (c1 * c1 + c2 * c2)
            Ic[k, 5] = iyy + m * (c0 * c0 + c2 * c2)
            Ic[k, 6] = izz + m * (c0 * c0 + c1 * c1)
            Ic[k, 7] = ixy - m * c0 * c1
            Ic[k, 8] = ixz - m * c0 * c2
            Ic[k, 9] = iyz - m * c1 * c2
            # F = I a + v x* (I v)
            n0, n1, n2, f0, f1, f2 = _inertia_mul(Ic, k, a0, a1, a2, a3, a4, a5)
            m0, m1, m2, l0, l1, l2 = _inertia_mul(Ic, k, w0, w1, w2, v0, v1, v2)
            F[k, 0] = n0 + (w1 * m2 - w2 * m1) + (v1 * l2 - v2 * l1)
            F[k, 1] = n1 + (w2 * m0 - w0 * m2) + (v2 * l0 - v0 * l2)
            F[k, 2] = n2 + (w0 * m1 - w1 * m0) + (v0 * l1 - v1 * l0)
            F[k, 3] = f0 + (w1 * l2 - w2 * l1)
            F[k, 4] = f1 + (w2 * l0 - w0 * l2)
            F[k, 5] = f2 + (w0 * l1 - w1 * l0)
        else:
            for r in range(10):
                Ic[k, r] = 0.0
            for r in range(6):
                F[k, r] = 0.0
    # ---- backward pass: joint bias forces C, composite inertias; the applied forces subtracted
    # from the left-hand side in Exudyn's order (module docstring), rhs = -lhs
    for k in range(NQ - 1, -1, -1):
        c = 0.0
        for r in range(6):
            c += Sm[k, r] * F[k, r]
        c -= H[k]
        fp, fd = K.pd_force(q, qt, S, k)
        c -= fp
        c -= fd
        if hold == 0:
            c -= Q[k]
        rhs[k] = -c
        p = I[NQ + k]
        if p >= 0:
            for r in range(6):
                F[p, r] += F[k, r]
            for r in range(10):
                Ic[p, r] += Ic[k, r]
    # ---- CRBA: M[i, j] = S_j . (Ic_i S_i) for j = i and the ancestors of i (lower part)
    for i in range(NQ):
        n0, n1, n2, f0, f1, f2 = _inertia_mul(Ic, i, Sm[i, 0], Sm[i, 1], Sm[i, 2], Sm[i, 3], Sm[i, 4], Sm[i, 5])
        j = i
        while j >= 0:
            M[i, j] = (Sm[j, 0] * n0 + Sm[j, 1] * n1 + Sm[j, 2] * n2
                       + Sm[j, 3] * f0 + Sm[j, 4] * f1 + Sm[j, 5] * f2)
            j = I[NQ + j]
    return ltl_solve_tree(M, rhs)


# ---- RK4 step ----------------------------------------------------------------------------
_RK_A = (0.0, 0.5, 0.5, 1.0)                 # Exudyn RK44: A[i, i-1]
_RK_B = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


@numba.njit(cache=True)
def exudyn_step_size(n_next, h):
    """The step Exudyn takes from t = (n_next-1) h to n_next h (adaptiveStep is on by default:
    UpdateCurrentTime clips currentTime + h to endTime)."""
    t0 = (n_next - 1) * h
    t1 = n_next * h
    if t0 + h > t1:
        return t1 - t0
    return h


@numba.njit(cache=True)
def step_packed(aT, aB, aI, aY, aC, n_next, h, hold):
    """One body step t_{n-1} -> t_n = n_next h in Exudyn's RK44 arrangement (CSolverExplicit.cpp:
    stage i evaluates q_i = q0 + (a_i h) K^q_{i-1}, v_i likewise, K^q_i = v_i, K^v_i = q̈(q_i, v_i),
    then q = q0 + sum_i (b_i h) K^q_i stage by stage), then ``kernels.end_of_step_v``.

    aT: the twin's buffer T (state X, G, D, work arrays); aB: body_exudyn.boundary's packed buffer
    of the unit (S: gains, targets, anchors; its F slot receives the held force); aY, aC: outputs
    and contact flags. ``hold`` 1: contact mode "step", J^T lambda of the start state held over
    the 4 stages. Returns end_of_step's status (0 fine, 1 NaN, 2 fall, 3 diverged) or 4 if the mass
    matrix was not positive definite."""
    X = _f64(aT, T_X, (2 * NQ,))
    G = _f64(aT, T_G, (K.G_LEN,))
    D = _f64(aT, T_D, (D_LEN,))
    Rs, os_, axes, pos, vel, lam, J = K.work_views_at(aT + 8 * T_W)
    t = T_TW
    Sm = _f64(aT, t + _T_S, (NQ, 6))
    V = _f64(aT, t + _T_V, (NQ, 6))
    A = _f64(aT, t + _T_A, (NQ, 6))
    F = _f64(aT, t + _T_F, (NQ, 6))
    Ic = _f64(aT, t + _T_IC, (NQ, 10))
    M = _f64(aT, t + _T_M, (NQ, NQ))
    Q = _f64(aT, t + _T_Q, (NQ,))
    rhs = _f64(aT, t + _T_RHS, (NQ,))
    KQ = _f64(aT, t + _T_KQ, (4, NQ))
    KV = _f64(aT, t + _T_KV, (4, NQ))
    qs = _f64(aT, t + _T_QS, (NQ,))
    vs = _f64(aT, t + _T_VS, (NQ,))
    H = _f64(aT, t + _T_HOLD, (NQ,))
    S = _f64(aB, B_S, (K.S_LEN,))
    Y = _f64(aY, 0, (K.Y_LEN,))
    I = numba.carray(as_voidptr(aI), (I_LEN,), np.int64)
    C = numba.carray(as_voidptr(aC), (K.NTIP,), np.int32)
    hs = exudyn_step_size(n_next, h)
    if hold:
        # Eqs. (A8), (A9) once, at the step's start state (anchor rule applied here), held
        K.contact_generalized_force(X[:NQ], X[NQ:], I, G, S, Rs, os_, axes, pos, vel, lam, J, H, False)
    else:
        for k in range(NQ):
            H[k] = 0.0
    ah = (0.0, _RK_A[1] * hs, _RK_A[2] * hs, _RK_A[3] * hs)
    for i in range(4):
        if i == 0:
            for k in range(NQ):
                qs[k] = X[k]
                vs[k] = X[NQ + k]
        else:
            a = ah[i]
            for k in range(NQ):
                qs[k] = X[k] + a * KQ[i - 1, k]
                vs[k] = X[NQ + k] + a * KV[i - 1, k]
        if dynamics(qs, vs, I, G, S, D, hold, Rs, os_, axes, pos, vel, lam, J, Sm, V, A, F, Ic, M, Q, H, rhs) != 0:
            return 4
        for k in range(NQ):
            KQ[i, k] = vs[k]
            KV[i, k] = rhs[k]
    for i in range(4):
        bh = _RK_B[i] * hs
        for k in range(NQ):
            X[k] += bh * KQ[i, k]
            X[NQ + k] += bh * KV[i, k]
    return K.end_of_step_v(X[:NQ], X[NQ:], I, G, S, Rs, os_, axes, pos, vel, lam, J, Y, C)


def step_op(ctx, n):
    """The step n -> n + 1 as a cosim.native op: ctx = [aT, aB, aI, aY, aC, h (bits)]; the contact
    mode is read from S at every step, as :meth:`body_numba.BodyUnit._step_impl` reads it."""
    c = numba.carray(as_voidptr(ctx), (5,), np.int64)
    h = numba.carray(as_voidptr(ctx + 40), (1,), np.float64)[0]
    mode = numba.carray(as_voidptr(c[1] + 8 * (B_S + K.S_MODE)), (1,), np.float64)[0]
    return step_packed(c[0], c[1], c[2], c[3], c[4], n + 1, h, 1 if mode == 1.0 else 0)


@numba.njit(cache=True)
def run_packed(aT, aB, aI, aY, aC, n0, h, hold, targets, limb_k):
    """Many steps in one call (open-loop replay, no Python per step): targets[m, :] (at the joints
    limb_k) are set before step n0 + m + 1. Returns (steps done, status)."""
    S = _f64(aB, B_S, (K.S_LEN,))
    for m in range(targets.shape[0]):
        for r in range(limb_k.shape[0]):
            S[K.S_QREF + limb_k[r]] = targets[m, r]
        st = step_packed(aT, aB, aI, aY, aC, n0 + m + 1, h, hold)
        if st != 0:
            return m + 1, st
    return targets.shape[0], 0


def mass_matrix(td: TreeData, q: np.ndarray) -> np.ndarray:
    """Full symmetric M(q) from the twin's CRBA (tests: against TreeData.mass_matrix), as L^T L of
    its factor."""
    from body_exudyn import boundary
    T = np.zeros(T_LEN)
    T[T_G:T_G + K.G_LEN] = td.G
    T[T_D:T_D + D_LEN] = model_array(td)
    Bb = np.zeros(boundary.B_LEN)
    S = Bb[boundary.B_S:boundary.B_S + K.S_LEN]
    q = np.ascontiguousarray(q, dtype=float)
    Wv = K.work_views(T[T_W:T_W + K.W_LEN])
    tw = T[T_TW:]
    views = (tw[_T_S:_T_V].reshape(NQ, 6), tw[_T_V:_T_A].reshape(NQ, 6), tw[_T_A:_T_F].reshape(NQ, 6),
             tw[_T_F:_T_IC].reshape(NQ, 6), tw[_T_IC:_T_M].reshape(NQ, 10), tw[_T_M:_T_Q].reshape(NQ, NQ),
             tw[_T_Q:_T_RHS], tw[_T_HOLD:TW_LEN], tw[_T_RHS:_T_KQ])
    st = dynamics(q, np.zeros(NQ), td.I, T[T_G:T_G + K.G_LEN], S, T[T_D:T_D + D_LEN], 1, *Wv, *views)
    if st:
        raise ArithmeticError("mass matrix not positive definite")
    Lf = np.zeros((NQ, NQ))
    Mv = views[5]
    for i in range(NQ):
        j = i
        while j >= 0:
            Lf[i, j] = Mv[i, j]
            j = int(td.I[NQ + j])
    return Lf.T @ Lf
