"""Compiled (numba) twin of the body step: the same 15-coordinate tree, forces and RK4 as
``body_exudyn`` (Exudyn ObjectKinematicTree + RK44), in one compiled call per step.

A research prototype (issue 13, part 5: "measure the limit"); the product body stays in Exudyn.
See README.md in this folder for the measured cost and agreement.

What one call of :func:`step_packed` (or :func:`step`) does, t_{n-1} -> t_n = n h:

* classical RK4 in exactly Exudyn's arrangement (CSolverExplicit.cpp, RK44): stage i evaluates
  q_i = q0 + (a_i h) K^q_{i-1}, v_i = v0 + (a_i h) K^v_{i-1} (a = 0, 1/2, 1/2, 1), K^q_i = v_i,
  K^v_i = qdd(q_i, v_i); then q = q0 + (b_i h) K^q_i added stage by stage (b = 1/6, 1/3, 1/3,
  1/6), the same for v. The step size is Exudyn's too: h, except when (n-1) h + h > n h in
  floating point, then n h - (n-1) h (Exudyn's adaptiveStep is on by default and
  ExudynModel.step sets currentTime = (n-1) h, endTime = n h);
* at each stage, qdd from M(q) qdd = Q(q, v) - C(q, v):
  - Q, contact "kernel" (default): :func:`applied_forces`, the statements of
    ``body_exudyn.kernels.joint_forces`` (PD of Eq. 4, waist of Eq. A6/8, anchored tip contact of
    Eq. A8 with the anchor rule at every stage, J^T lambda) on the product's kernels
    ``frames`` and ``contact_forces``, with the work views passed in (the product's
    ``work_views()`` costs ~0.6 us a call); bit-identical to joint_forces (verify.py checks);
  - Q, contact "spatial": the same PD and contact law, but the tip velocity from the link's
    spatial velocity and lambda applied as a spatial force in the RNEA (no Jacobians);
  - C (Coriolis, centrifugal, gravity) by the recursive Newton-Euler algorithm and M by the
    composite-rigid-body algorithm, both with spatial vectors in world axes about a reference
    point at this stage's front-body COM (so the numbers stay small when the robot has walked
    metres from the world origin), reusing the frames of ``kernels.frames``. Gravity is the
    base acceleration -g, as in Exudyn's tree;
  - the solve: M = L^T L, Featherstone's factorisation with the tree's branch-induced sparsity
    (no fill-in; RBDA Sec. 6.5) unrolled for this parent array (_ltl_tree.py, gen_ltl.py), or a
    dense 15 x 15 Cholesky, or the L^T L loop (SOLVERS), in place;
* after the step :func:`end_of_step_v`, the statements of ``kernels.end_of_step`` with views
  (anchors cleared above ground, output array Y, contact flags, NaN/blow-up/fall status);
  bit-identical to it (verify.py checks). :func:`step` (array arguments, via numba's dispatcher)
  calls ``kernels.end_of_step`` itself.

Not bit-identical to Exudyn: Exudyn composes 6x6 Pluecker transforms link by link in link
coordinates (Xup, T66TransformInertia, RNEA and CRBA in CObjectKinematicTree.cpp) and solves
with Eigen's PartialPivLU; this twin works in world axes and uses L^T L. The forces are the same
function of (q, v), so the two differ by round-off per stage (README.md, verify.py).

:class:`TwinBodyUnit` is ``body_exudyn.BodyUnit`` with the Exudyn model replaced by this step:
the same parameters, variables, getters and setters (inherited), the same initial state.
"""
from __future__ import annotations

import math

import numba
import numpy as np
from pathlib import Path


from body_exudyn import kernels as K
from cosim.ccall import as_voidptr, entry_point
from body_exudyn.model import NQ, TreeData
from body_exudyn.unit import BodyUnit

if not (Path(__file__).with_name("_ltl_tree.py")).is_file():  # generated, not in git: make it once
    import subprocess
    import sys
    subprocess.run([sys.executable, str(Path(__file__).with_name("gen_ltl.py"))], check=True)
try:
    from ._ltl_tree import PARENT as _LTL_PARENT, ltl_solve_tree
except ImportError:  # run as a script / from this folder
    from _ltl_tree import PARENT as _LTL_PARENT, ltl_solve_tree

#: solvers of M qdd = Q - C: the tree's L^T L unrolled (_ltl_tree.py, default), a dense 15 x 15
#: Cholesky, and the same L^T L as a loop over the parent array
SOLVERS = {"ltl-unrolled": 0, "dense-cholesky": 1, "ltl-loop": 2}
#: the contact force: the product's joint_forces (J^T lambda), or the same law as spatial forces
CONTACT_MODES = {"kernel": 0, "spatial": 1}

# ---- layout of the twin's float64 work array TW ---------------------------------------
_T_S = 0                      # 15 x 6 motion subspaces (angular, linear), world axes
_T_V = _T_S + 6 * NQ          # 15 x 6 link spatial velocities
_T_A = _T_V + 6 * NQ          # 15 x 6 velocity-product + gravity accelerations
_T_F = _T_A + 6 * NQ          # 15 x 6 spatial forces (RNEA backward pass)
_T_IC = _T_F + 6 * NQ         # 15 x 10 composite inertias (m, h = m c (3), Ibar xx yy zz xy xz yz)
_T_M = _T_IC + 10 * NQ        # 15 x 15 mass matrix, then its factor (lower part)
_T_Q = _T_M + NQ * NQ         # 15 generalized applied force (joint_forces)
_T_RHS = _T_Q + NQ            # 15 rhs, solved in place -> qdd
_T_KQ = _T_RHS + NQ           # 4 x 15 stage derivatives of q
_T_KV = _T_KQ + 4 * NQ        # 4 x 15 stage derivatives of v
_T_QS = _T_KV + 4 * NQ        # 15 stage q
_T_VS = _T_QS + NQ            # 15 stage v
TW_LEN = _T_VS + NQ

# ---- layout of the constant model array D ------------------------------------------------
_D_MASS = 0                   # 15 masses
_D_COM = _D_MASS + NQ         # 15 x 3 COM in link frame
_D_IN = _D_COM + 3 * NQ       # 15 x 3 x 3 inertia about the COM, link frame
_D_G = _D_IN + 9 * NQ         # 3 gravity vector
D_LEN = _D_G + 3


def model_array(td: TreeData) -> np.ndarray:
    """The tree's mass properties and gravity packed for the kernels (from body_exudyn's TreeData)."""
    D = np.zeros(D_LEN)
    D[_D_MASS:_D_MASS + NQ] = td.mass
    D[_D_COM:_D_COM + 3 * NQ] = td.com.ravel()
    D[_D_IN:_D_IN + 9 * NQ] = td.inertia.ravel()
    D[_D_G:_D_G + 3] = td.gvec
    return D


@numba.njit(cache=True)
def twin_views(TW):
    """The twin's work array as views (layout _T_*): S, V, A, F, Ic, M, Q, rhs, KQ, KV, qs, vs."""
    return (TW[_T_S:_T_V].reshape((NQ, 6)), TW[_T_V:_T_A].reshape((NQ, 6)),
            TW[_T_A:_T_F].reshape((NQ, 6)), TW[_T_F:_T_IC].reshape((NQ, 6)),
            TW[_T_IC:_T_M].reshape((NQ, 10)), TW[_T_M:_T_Q].reshape((NQ, NQ)),
            TW[_T_Q:_T_RHS], TW[_T_RHS:_T_KQ], TW[_T_KQ:_T_KV].reshape((4, NQ)),
            TW[_T_KV:_T_QS].reshape((4, NQ)), TW[_T_QS:_T_VS], TW[_T_VS:TW_LEN])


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
def applied_forces(q, qt, I, G, S, Rs, os_, axes, pos, vel, lam, J, out):
    """``kernels.joint_forces`` with the work views passed in (same arithmetic, same order: the
    result is bit-identical, checked in verify.py): PD of Eq. 4 / waist of Eq. A6, and with contact
    on the frames, the tips, the anchored contact of Eq. A8 (anchor rule at every stage, by
    kernels.contact_forces) and J^T lambda. A tip above the ground gets no Jacobian or velocity
    (contact_forces reads them only at z <= 0). Calling joint_forces itself would cost its
    work_views() (7 reshapes, ~0.6 us) per stage."""
    for k in range(NQ):
        out[k] = -S[K.S_KP + k] * (q[k] - S[K.S_QREF + k]) - S[K.S_KD + k] * qt[k]
    K.frames(q, I, G, Rs, os_, axes)
    if S[K.S_CONTACT_ON] > 0.5:
        for i in range(K.NTIP):
            K.tip_position(I, G, Rs, os_, pos, i)
            if pos[i, 2] <= 0.0:
                K.tip_jacobian_velocity(qt, I, os_, axes, pos, vel, J, i)
        K.contact_forces(pos, vel, S, True, lam)
        for i in range(K.NTIP):
            if lam[i, 0] != 0.0 or lam[i, 1] != 0.0 or lam[i, 2] != 0.0:
                for k in range(NQ):
                    out[k] += J[i, 0, k] * lam[i, 0] + J[i, 1, k] * lam[i, 1] + J[i, 2, k] * lam[i, 2]


@numba.njit(cache=True)
def _contact_spatial(I, G, S, Rs, os_, V, F, pos, vel, lam, p0x, p0y, p0z):
    """Contact mode 1: the tips' positions from the frames (as kernels.tip_kinematics), their
    velocities from the links' spatial velocities (v + w x r instead of J q_t), Eq. A8 by
    kernels.contact_forces (same anchor rule), and lambda applied as the spatial force
    (r x lambda, lambda) on the tip's link in the RNEA (instead of J^T lambda): no Jacobians."""
    for i in range(K.NTIP):
        L = I[2 * NQ + i]
        K.tip_position(I, G, Rs, os_, pos, i)
        rx = pos[i, 0] - p0x
        ry = pos[i, 1] - p0y
        rz = pos[i, 2] - p0z
        vel[i, 0] = V[L, 3] + (V[L, 1] * rz - V[L, 2] * ry)
        vel[i, 1] = V[L, 4] + (V[L, 2] * rx - V[L, 0] * rz)
        vel[i, 2] = V[L, 5] + (V[L, 0] * ry - V[L, 1] * rx)
    K.contact_forces(pos, vel, S, True, lam)
    for i in range(K.NTIP):
        l0 = lam[i, 0]
        l1 = lam[i, 1]
        l2 = lam[i, 2]
        if l0 != 0.0 or l1 != 0.0 or l2 != 0.0:
            L = I[2 * NQ + i]
            rx = pos[i, 0] - p0x
            ry = pos[i, 1] - p0y
            rz = pos[i, 2] - p0z
            F[L, 0] -= ry * l2 - rz * l1
            F[L, 1] -= rz * l0 - rx * l2
            F[L, 2] -= rx * l1 - ry * l0
            F[L, 3] -= l0
            F[L, 4] -= l1
            F[L, 5] -= l2


@numba.njit(cache=True)
def dynamics(q, qt, I, G, S, D, solver, cmode, Rs, os_, axes, pos, vel, lam, J, Sm, V, A, F, Ic, M, Q, rhs):
    """qdd at (q, qt) into rhs: M qdd = Q - C. Returns 0, or 1 if M is not positive definite.

    cmode 0: Q is the product's force (applied_forces = kernels.joint_forces: PD, waist, contact
    J^T lambda); cmode 1: PD and waist as there, contact by _contact_spatial.
    The array arguments after ``cmode`` are the views of kernels.work_views(W) and twin_views(TW)."""
    # applied generalized forces (and the frames Rs, os_, axes that the dynamics reuse)
    if cmode == 0:
        applied_forces(q, qt, I, G, S, Rs, os_, axes, pos, vel, lam, J, Q)
    else:
        for k in range(NQ):
            Q[k] = -S[K.S_KP + k] * (q[k] - S[K.S_QREF + k]) - S[K.S_KD + k] * qt[k]
        K.frames(q, I, G, Rs, os_, axes)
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
    if cmode != 0 and S[K.S_CONTACT_ON] > 0.5:
        _contact_spatial(I, G, S, Rs, os_, V, F, pos, vel, lam, p0x, p0y, p0z)
    # ---- backward pass: joint bias forces C (into rhs as Q - C), composite inertias
    for k in range(NQ - 1, -1, -1):
        c = 0.0
        for r in range(6):
            c += Sm[k, r] * F[k, r]
        rhs[k] = Q[k] - c
        p = I[NQ + k]
        if p >= 0:
            for r in range(6):
                F[p, r] += F[k, r]
            for r in range(10):
                Ic[p, r] += Ic[k, r]
    # ---- CRBA: M[i, j] = S_j . (Ic_i S_i) for j = i and the ancestors of i (lower part)
    if solver != 0:                   # dense Cholesky reads the whole lower part
        for i in range(NQ):
            for j in range(i):
                M[i, j] = 0.0
    for i in range(NQ):
        n0, n1, n2, f0, f1, f2 = _inertia_mul(Ic, i, Sm[i, 0], Sm[i, 1], Sm[i, 2], Sm[i, 3], Sm[i, 4], Sm[i, 5])
        j = i
        while j >= 0:
            M[i, j] = (Sm[j, 0] * n0 + Sm[j, 1] * n1 + Sm[j, 2] * n2
                       + Sm[j, 3] * f0 + Sm[j, 4] * f1 + Sm[j, 5] * f2)
            j = I[NQ + j]
    if solver == 0:
        return ltl_solve_tree(M, rhs)
    if solver == 2:
        return _ltl_solve(M, rhs, I)
    return _cholesky_inplace(M, rhs)


@numba.njit(cache=True)
def _ltl_solve(M, x, I):
    """Featherstone's L^T L factorisation of a tree's mass matrix (branch-induced sparsity, no
    fill-in; lower part M[i, j], j an ancestor of i), then x := M^-1 x in place."""
    for k in range(NQ - 1, -1, -1):
        d = M[k, k]
        if not d > 0.0:
            return 1
        d = math.sqrt(d)
        M[k, k] = d
        i = I[NQ + k]
        while i >= 0:
            M[k, i] /= d
            i = I[NQ + i]
        i = I[NQ + k]
        while i >= 0:
            lki = M[k, i]
            j = i
            while j >= 0:
                M[i, j] -= lki * M[k, j]
                j = I[NQ + j]
            i = I[NQ + i]
    # L^T y = x
    for i in range(NQ - 1, -1, -1):
        x[i] /= M[i, i]
        j = I[NQ + i]
        while j >= 0:
            x[j] -= M[i, j] * x[i]
            j = I[NQ + j]
    # L z = y
    for i in range(NQ):
        j = I[NQ + i]
        while j >= 0:
            x[i] -= M[i, j] * x[j]
            j = I[NQ + j]
        x[i] /= M[i, i]
    return 0


@numba.njit(cache=True)
def _cholesky_inplace(M, x):
    """Dense Cholesky of the full symmetric M (lower part used), x := M^-1 x."""
    for j in range(NQ):
        s = M[j, j]
        for k in range(j):
            s -= M[j, k] * M[j, k]
        if not s > 0.0:
            return 1
        d = math.sqrt(s)
        M[j, j] = d
        for i in range(j + 1, NQ):
            s = M[i, j]
            for k in range(j):
                s -= M[i, k] * M[j, k]
            M[i, j] = s / d
    for i in range(NQ):
        s = x[i]
        for k in range(i):
            s -= M[i, k] * x[k]
        x[i] = s / M[i, i]
    for i in range(NQ - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, NQ):
            s -= M[k, i] * x[k]
        x[i] = s / M[i, i]
    return 0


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
def rk4v(X, hs, I, G, S, D, solver, cmode, Rs, os_, axes, pos, vel, lam, J, Sm, V, A, F, Ic, M, Q, rhs,
         KQ, KV, qs, vs):
    """X = [q, v] advanced by one RK4 step of size hs in place (all work arrays passed as views).
    Returns 0 or 4 (M not positive definite)."""
    a1 = _RK_A[1] * hs
    a2 = _RK_A[2] * hs
    a3 = _RK_A[3] * hs
    for i in range(4):
        if i == 0:
            for k in range(NQ):
                qs[k] = X[k]
                vs[k] = X[NQ + k]
        else:
            ah = a1 if i == 1 else (a2 if i == 2 else a3)
            for k in range(NQ):
                qs[k] = X[k] + ah * KQ[i - 1, k]
                vs[k] = X[NQ + k] + ah * KV[i - 1, k]
        if dynamics(qs, vs, I, G, S, D, solver, cmode, Rs, os_, axes, pos, vel, lam, J,
                    Sm, V, A, F, Ic, M, Q, rhs) != 0:
            return 4
        for k in range(NQ):
            KQ[i, k] = vs[k]
            KV[i, k] = rhs[k]
    for i in range(4):
        bh = _RK_B[i] * hs
        for k in range(NQ):
            X[k] += bh * KQ[i, k]
            X[NQ + k] += bh * KV[i, k]
    return 0


@numba.njit(cache=True)
def end_of_step_v(q, qt, I, G, S, Rs, os_, axes, pos, vel, lam, J, Y, C):
    """``kernels.end_of_step`` with the work views passed in (same statements, same order:
    bit-identical Y, C, S, checked in verify.py); the product's version costs a work_views()."""
    status = 0
    for k in range(NQ):
        if not (np.isfinite(q[k]) and np.isfinite(qt[k])):
            status = 1
    if status == 1:
        return 1
    for k in range(NQ):
        if abs(q[k]) > 1e3 or abs(qt[k]) > 1e4:
            return 3
    K.tip_kinematics(q, qt, I, G, Rs, os_, axes, pos, vel, J)
    K.contact_forces(pos, vel, S, False, lam)
    for i in range(K.NTIP):
        if pos[i, 2] > 0.0:
            S[K.S_ASET + i] = 0.0
    for k in range(NQ):
        Y[K.Y_Q + k] = q[k]
        Y[K.Y_QT + k] = qt[k]
    for i in range(K.NTIP):
        c = 1.0 if (pos[i, 2] <= 0.0 and S[K.S_CONTACT_ON] > 0.5) else 0.0
        Y[K.Y_CONTACT + i] = c
        C[i] = 1 if c > 0.5 else 0
        for r in range(3):
            Y[K.Y_TIP + 3 * i + r] = pos[i, r]
            Y[K.Y_GRF + 3 * i + r] = lam[i, r]
        hl = I[2 * NQ + K.NTIP + i]
        Y[K.Y_HIP_Z + i] = os_[hl, 2]
        if c > 0.5 and S[K.S_ASET + i] > 0.5:
            dx = pos[i, 0] - S[K.S_ANCHOR + 3 * i]
            dy = pos[i, 1] - S[K.S_ANCHOR + 3 * i + 1]
            Y[K.Y_SLIP + i] = np.sqrt(dx * dx + dy * dy)
        else:
            Y[K.Y_SLIP + i] = 0.0
    Y[K.Y_VX] = qt[0]
    Y[K.Y_WAIST_Z] = os_[6, 2]
    if S[K.S_CONTACT_ON] > 0.5 and K.lowest_point(Y) < S[K.S_FALL]:
        return 2
    return 0


@numba.njit(cache=True)
def step(X, n_next, h, I, G, S, W, D, TW, Y, C, solver, cmode):
    """One body step t_{n-1} -> t_n = n_next h, the twin of BodyUnit.step() (array arguments;
    the product's kernels.end_of_step; the unit uses step_packed, same numbers, fewer overheads):

    X [q (15), v (15)] state, advanced in place; the joint targets are S[S_QREF + k] (as the
    product's setter writes them); the anchors live in S too. Y, C: the product's output array
    and contact flags. Returns end_of_step's status (0 fine, 1 NaN, 2 fall, 3 diverged) or 4 if
    the mass matrix was not positive definite."""
    hs = exudyn_step_size(n_next, h)
    Rs, os_, axes, pos, vel, lam, J = K.work_views(W)
    Sm, V, A, F, Ic, M, Q, rhs, KQ, KV, qs, vs = twin_views(TW)
    if rk4v(X, hs, I, G, S, D, solver, cmode, Rs, os_, axes, pos, vel, lam, J, Sm, V, A, F, Ic, M, Q, rhs,
            KQ, KV, qs, vs) != 0:
        return 4
    return K.end_of_step(X[:NQ], X[NQ:], I, G, S, W, Y, C)


# ---- the packed call: one buffer, views by address (numba's reshape costs ~80 ns a view) ----
T_X = 0
T_G = T_X + 2 * NQ
T_D = T_G + K.G_LEN
T_W = T_D + D_LEN
T_TW = T_W + K.W_LEN
T_LEN = T_TW + TW_LEN
I_LEN = 2 * NQ + 2 * K.NTIP


@numba.njit(cache=True, inline="always")
def _f64(a, off, shape):
    return numba.carray(as_voidptr(a + 8 * off), shape, np.float64)


@numba.njit(cache=True)
def step_packed(aT, aS, aI, aY, aC, n_next, h, solver, cmode):
    """:func:`step` on the twin's packed buffer T (X, G, D, W, TW at T_*) and the product's S, I,
    Y, C, all given by address; ends with end_of_step_v. Returns the same status."""
    X = _f64(aT, T_X, (2 * NQ,))
    G = _f64(aT, T_G, (K.G_LEN,))
    D = _f64(aT, T_D, (D_LEN,))
    w = T_W
    Rs = _f64(aT, w, (NQ, 3, 3))
    os_ = _f64(aT, w + 135, (NQ, 3))
    axes = _f64(aT, w + 180, (NQ, 3))
    pos = _f64(aT, w + 225, (K.NTIP, 3))
    vel = _f64(aT, w + 237, (K.NTIP, 3))
    lam = _f64(aT, w + 249, (K.NTIP, 3))
    J = _f64(aT, w + 261, (K.NTIP, 3, NQ))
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
    S = _f64(aS, 0, (K.S_LEN,))
    Y = _f64(aY, 0, (K.Y_LEN,))
    I = numba.carray(as_voidptr(aI), (I_LEN,), np.int64)
    C = numba.carray(as_voidptr(aC), (K.NTIP,), np.int32)
    hs = exudyn_step_size(n_next, h)
    if rk4v(X, hs, I, G, S, D, solver, cmode, Rs, os_, axes, pos, vel, lam, J, Sm, V, A, F, Ic, M, Q, rhs,
            KQ, KV, qs, vs) != 0:
        return 4
    return end_of_step_v(X[:NQ], X[NQ:], I, G, S, Rs, os_, axes, pos, vel, lam, J, Y, C)


@numba.njit(cache=True)
def run_packed(aT, aS, aI, aY, aC, n0, h, solver, cmode, targets, limb_k):
    """Many steps in one call (the compute alone, no Python per step; open-loop replay):
    targets[m, :] (at joints limb_k) are set before step n0 + m + 1. Returns (steps done, status)."""
    S = _f64(aS, 0, (K.S_LEN,))
    for m in range(targets.shape[0]):
        for r in range(limb_k.shape[0]):
            S[K.S_QREF + limb_k[r]] = targets[m, r]
        st = step_packed(aT, aS, aI, aY, aC, n0 + m + 1, h, solver, cmode)
        if st != 0:
            return m + 1, st
    return targets.shape[0], 0


def _dyn(q, qt, td, S, W, TW, solver, cmode=0):
    return dynamics(q, qt, td.I, td.G, S, model_array(td), solver, cmode, *K.work_views(W), *twin_views(TW)[:8])


def mass_matrix(td: TreeData, S: np.ndarray, q: np.ndarray, qt: np.ndarray | None = None) -> np.ndarray:
    """Full symmetric M(q) from the twin's CRBA, as L L^T of its dense Cholesky factor (tests:
    compare with TreeData.mass_matrix)."""
    qt = np.zeros(NQ) if qt is None else qt
    W, TW = np.zeros(K.W_LEN), np.zeros(TW_LEN)
    S = S.copy()
    S[K.S_CONTACT_ON] = 0.0
    _dyn(q, qt, td, S, W, TW, 1)
    Mv = TW[_T_M:_T_Q].reshape((NQ, NQ))
    # dynamics factorised M in place: L L^T back to M
    L = np.tril(Mv)
    return L @ L.T


def acceleration(td: TreeData, S: np.ndarray, q: np.ndarray, qt: np.ndarray, solver: int = 0,
                 cmode: int = 0) -> np.ndarray:
    """qdd(q, qt) (anchors in S are used and may be set, as at an RK stage)."""
    W, TW = np.zeros(K.W_LEN), np.zeros(TW_LEN)
    st = _dyn(np.asarray(q, float), np.asarray(qt, float), td, S, W, TW, solver, cmode)
    if st:
        raise ArithmeticError("mass matrix not positive definite")
    return TW[_T_RHS:_T_KQ].copy()


# ---- the twin as a co-simulation unit ----------------------------------------------------
class TwinBodyUnit(BodyUnit):
    """``body_exudyn.BodyUnit`` whose step is :func:`step_packed` instead of Exudyn's tree and solver.

    Parameters, variables, initial posture, kappa0, getters and setters are the product's
    (inherited). ``initialize`` is the product's too (it builds the Exudyn model, which is then
    left unused): the twin starts from that model's initial q, q_t and steps the product's S
    (gains, targets, anchors), filling the product's Y and C. Only a few attributes of BodyUnit
    are used (p, td, S, Y, C, model.coordinates()), because the product is edited concurrently.

    ``solver``: see SOLVERS (0: the tree's L^T L unrolled, default; 1: dense Cholesky; 2: L^T L
    loop). ``contact``: CONTACT_MODES ("kernel": the product's force function, J^T lambda,
    default; "spatial": the same contact law applied as spatial forces in the RNEA)."""

    def __init__(self, name: str = "body", *, solver: int = 0, contact: str = "kernel", **params: float):
        super().__init__(name, **params)
        self.solver = int(solver)
        self.cmode = CONTACT_MODES[contact]

    def _initialize_impl(self, step_size: float) -> None:
        super()._initialize_impl(step_size)          # product set-up (S, Y, C, initial outputs)
        td = self.td
        if tuple(int(p) for p in td.parent) != _LTL_PARENT:
            raise RuntimeError("the tree changed: rerun research/compiled_twin/gen_ltl.py")
        q0, qt0 = self.model.coordinates()
        self.T = T = np.zeros(T_LEN)
        self.X = T[T_X:T_X + 2 * NQ]
        self.X[:NQ], self.X[NQ:] = q0, qt0
        T[T_G:T_G + K.G_LEN] = td.G
        T[T_D:T_D + D_LEN] = model_array(td)
        self.W = T[T_W:T_W + K.W_LEN]
        self.TW = T[T_TW:T_TW + TW_LEN]
        self._Itw = np.ascontiguousarray(td.I, dtype=np.int64)
        for a, dt, n in ((self.S, np.float64, K.S_LEN), (self.Y, np.float64, K.Y_LEN), (self.C, np.int32, K.NTIP)):
            assert a.dtype == dt and a.flags.c_contiguous and a.shape == (n,)
        self._keep = (T, self._Itw, self.S, self.Y, self.C)
        self._addr = (T.ctypes.data, self.S.ctypes.data, self._Itw.ctypes.data, self.Y.ctypes.data,
                      self.C.ctypes.data)
        self._ep = entry_point(step_packed, "int64(intp, intp, intp, intp, intp, int64, float64, int64, int64)")
        self._h = float(step_size)

    def _step_impl(self) -> None:
        aT, aS, aI, aY, aC = self._addr
        st = self._ep(aT, aS, aI, aY, aC, self.n + 1, self._h, self.solver, self.cmode)
        if st != 0:
            self._fail(st)

    def run_targets(self, targets: np.ndarray, limb_k=None) -> tuple[int, int]:
        """Steps with targets[m] (8 limb targets, order theta_ref_1_1 .. theta_ref_4_2) before
        step m, all in one compiled call (no Python per step). Returns (steps done, status)."""
        from body_exudyn.model import LIMB_JOINT
        if limb_k is None:
            limb_k = np.array([LIMB_JOINT[(i, j)] for i in (1, 2, 3, 4) for j in (1, 2)], dtype=np.int64)
        aT, aS, aI, aY, aC = self._addr
        done, st = run_packed(aT, aS, aI, aY, aC, self.n, self._h, self.solver, self.cmode,
                              np.ascontiguousarray(targets, dtype=np.float64), limb_k)
        self.n += int(done)
        return int(done), int(st)

    def _fail(self, st: int) -> None:
        from cosim.unit import StepFailed
        t = (self.n + 1) * self.step_size
        if st == 1:
            raise StepFailed(self.name, "nan", f"non-finite state at step {self.n + 1}")
        if st == 3:
            raise StepFailed(self.name, "diverged",
                             f"state blew up (|q| > 1e3 or |dq/dt| > 1e4) at step {self.n + 1}")
        if st == 4:
            raise StepFailed(self.name, "solver-error", f"mass matrix not positive definite at step {self.n + 1}")
        low = K.lowest_point(self.Y)
        raise StepFailed(self.name, "fall", f"body below fall_height={self.p.fall_height} m (lowest hip/COM/waist "
                                            f"at {low:.4g} m) at t={t:.4f} s")

    def state(self) -> np.ndarray:
        """[q, q_t] of the twin (a copy)."""
        return self.X.copy()

    def identity(self) -> dict:
        return {**super().identity(), "twin": "research/compiled_twin", "solver": self.solver, "contact": self.cmode}
