"""Compiled (numba) kernels of the body: kinematics, the tip contact and the end of a step.

Both bodies use them: ``body_exudyn`` (Exudyn's ObjectKinematicTree, RK44) and ``body_numba``
(the compiled twin of the same tree). What they compute:

* the limb PD of Eq. (4) and the passive waist of Eqs. (A6), (8) in Exudyn's arithmetic,
  :func:`pd_force`: f_PD = P (u_o - q) + D (v_o - q_t) with P = kappa (legs) / kappa_w (waist),
  u_o = theta* (targets), D = sigma / sigma_w, v_o = 0. In the Exudyn body these are the tree's
  built-in jointPControlVector, jointPositionOffsetVector, jointDControlVector,
  jointVelocityOffsetVector (exact at every RK stage); the twin evaluates this function;
* the ground reaction of Eqs. (A8), (A9), :func:`contact_generalized_force`: lambda_i =
  -K_TL (r_i - r*_i) - D_TL rdot_i while r_i3 <= 0, mapped to generalized forces by J_i^T lambda_i
  (J_i = d r_i / d q, the tip Jacobian; the minimal-coordinate form of Eq. A9), with the anchor
  rule of :func:`contact_forces`. Contact mode "stage": at every RK stage (Exudyn: the force user
  function); mode "step": once per step at the step's start state, held over the step
  (Exudyn: the tree's jointForceVector);
* the end of a step, :func:`end_of_step_v`: anchors released, outputs, checks.

The kinematics below reproduce Exudyn's KinematicTree convention for a tree
with identity joint transformations: the frame of joint k is its parent's frame
translated by ``offset[k]`` (in parent coordinates), then moved by the joint
(translation along, or rotation about, the joint's local x/y/z axis).  Tip
positions are checked against Exudyn's own link outputs in
tests/test_body_kinematics.py to 1e-12.

Layout of the packed arrays (built in tree.py):

``I`` (int64):   [0:15) joint type (0,1,2 prismatic x,y,z; 3,4,5 revolute x,y,z),
                 [15:30) parent (-1 = base), [30:34) tip link, [34:38) hip link
``G`` (float64): [0:45) joint offsets (15x3), [45:57) tip local positions (4x3),
                 [57:60) base offset
``S`` (float64): state/parameters changed between steps, see ``S_*`` offsets.
``W`` (float64): work array, see :func:`work_views` (and :func:`work_views_at`, the same layout
                 from an address, without numba's reshape cost).
"""
from __future__ import annotations

import numba
import numpy as np

from cosim.ccall import as_voidptr

NQ = 15
NTIP = 4

# offsets in S
S_KP = 0            # 15 P gains (root: 0, waist: kappa_w, limbs: kappa_ij)
S_KD = 15           # 15 D gains
S_QREF = 30         # 15 targets (root 0, waist 0, limbs theta*_ij)
S_K = 45            # K_TL diag (3)
S_D = 48            # D_TL diag (3)
S_ANCHOR = 51       # 4x3 anchors r*_i
S_ASET = 63         # 4 flags: anchor set (1.0) or not (0.0)
S_CONTACT_ON = 67   # 1.0: contact model active
S_FALL = 68         # fall_height (m)
S_MODE = 69         # contact mode: 0 stage, 1 step (params.CONTACT_MODES)
S_LEN = 70

# offsets in the output array Y (end_of_step fills it; unit.py names each slot)
Y_Q = 0             # 15 coordinates q
Y_QT = 15           # 15 rates dq/dt
Y_CONTACT = 30      # 4 contact flags (1.0 / 0.0)
Y_TIP = 34          # 4x3 tip positions (world)
Y_GRF = 46          # 4x3 ground reaction forces
Y_HIP_Z = 58        # 4 hip heights
Y_SLIP = 62         # 4 slip distances
Y_VX = 66           # forward speed dx_1
Y_WAIST_Z = 67      # world height of the waist joint (rear-body origin)
Y_LEN = 68

# offsets in G
G_OFF = 0
G_TIP = 45
G_BASE = 57
G_LEN = 60


@numba.njit(cache=True, inline="always")
def _rot_mul(R, axis, c, s, out):
    """out = R * Rot_axis(angle)  (c = cos, s = sin)."""
    for r in range(3):
        a0 = R[r, 0]
        a1 = R[r, 1]
        a2 = R[r, 2]
        if axis == 0:
            out[r, 0] = a0
            out[r, 1] = a1 * c + a2 * s
            out[r, 2] = -a1 * s + a2 * c
        elif axis == 1:
            out[r, 0] = a0 * c - a2 * s
            out[r, 1] = a1
            out[r, 2] = a0 * s + a2 * c
        else:
            out[r, 0] = a0 * c + a1 * s
            out[r, 1] = -a0 * s + a1 * c
            out[r, 2] = a2


@numba.njit(cache=True)
def frames(q, I, G, Rs, os_, axes):
    """Forward kinematics: rotation Rs[k] (3x3) and origin os_[k] of every joint frame,
    and the world direction axes[k] of each joint axis."""
    for k in range(NQ):
        jt = I[k]
        p = I[NQ + k]
        ax = jt % 3
        # parent frame
        if p < 0:
            for r in range(3):
                for c in range(3):
                    Rs[k, r, c] = 1.0 if r == c else 0.0
                os_[k, r] = G[G_BASE + r]
            # pre-joint rotation = identity
            for r in range(3):
                os_[k, r] += G[G_OFF + 3 * k + r]
                axes[k, r] = 1.0 if r == ax else 0.0
        else:
            for r in range(3):
                acc = os_[p, r]
                for c in range(3):
                    acc += Rs[p, r, c] * G[G_OFF + 3 * k + c]
                os_[k, r] = acc
                axes[k, r] = Rs[p, r, ax]
            for r in range(3):
                for c in range(3):
                    Rs[k, r, c] = Rs[p, r, c]
        if jt < 3:
            for r in range(3):
                os_[k, r] += axes[k, r] * q[k]
        else:
            cq = np.cos(q[k])
            sq = np.sin(q[k])
            _rot_mul(Rs[k], ax, cq, sq, Rs[k])  # row-wise, safe in place


@numba.njit(cache=True, inline="always")
def tip_position(I, G, Rs, os_, pos, i):
    """World position pos[i] of tip i from the joint frames."""
    L = I[2 * NQ + i]
    for r in range(3):
        acc = os_[L, r]
        for c in range(3):
            acc += Rs[L, r, c] * G[G_TIP + 3 * i + c]
        pos[i, r] = acc


@numba.njit(cache=True, inline="always")
def tip_jacobian_velocity(qt, I, os_, axes, pos, vel, J, i):
    """Jacobian J[i] (3 x 15) and velocity vel[i] of tip i (world frame)."""
    L = I[2 * NQ + i]
    for k in range(NQ):
        for r in range(3):
            J[i, r, k] = 0.0
    k = L
    while k >= 0:
        if I[k] < 3:
            for r in range(3):
                J[i, r, k] = axes[k, r]
        else:
            dx = pos[i, 0] - os_[k, 0]
            dy = pos[i, 1] - os_[k, 1]
            dz = pos[i, 2] - os_[k, 2]
            J[i, 0, k] = axes[k, 1] * dz - axes[k, 2] * dy
            J[i, 1, k] = axes[k, 2] * dx - axes[k, 0] * dz
            J[i, 2, k] = axes[k, 0] * dy - axes[k, 1] * dx
        k = I[NQ + k]
    for r in range(3):
        acc = 0.0
        for k in range(NQ):
            acc += J[i, r, k] * qt[k]
        vel[i, r] = acc


@numba.njit(cache=True)
def tip_kinematics(q, qt, I, G, Rs, os_, axes, pos, vel, J):
    """Tip positions pos[i], velocities vel[i] and Jacobians J[i] (3 x 15), world frame."""
    frames(q, I, G, Rs, os_, axes)
    for i in range(NTIP):
        tip_position(I, G, Rs, os_, pos, i)
        tip_jacobian_velocity(qt, I, os_, axes, pos, vel, J, i)


@numba.njit(cache=True)
def contact_forces(pos, vel, S, update_anchor, lam):
    """Eq. (A8) for the four tips; lam[i] = force on tip i from the ground (world).

    Anchor rule: if the tip is at/below the ground (z <= 0) and has no anchor, the
    anchor r*_i is set (only if ``update_anchor``, i.e. at every RK stage) from this
    evaluation: the touchdown point on the ground plane, r* = r - v z/v_z (the tip
    path linearly back-extrapolated to z = 0; r* = (x, y, 0) if v_z >= 0).  So the
    anchor is fixed at the first RK stage that finds the tip below ground, and is
    nearly independent of where in the step that stage lies.  The anchor is cleared
    by :func:`end_of_step` when the end-of-step tip is above the ground."""
    on = S[S_CONTACT_ON] > 0.5
    for i in range(NTIP):
        if on and pos[i, 2] <= 0.0:
            if S[S_ASET + i] < 0.5:
                # touchdown point r*: the tip path back-extrapolated to the ground plane,
                # r* = r - v s with s = z / v_z (time since the crossing); r*_z = 0
                vz = vel[i, 2]
                s = pos[i, 2] / vz if vz < 0.0 else 0.0
                ax_ = pos[i, 0] - vel[i, 0] * s
                ay_ = pos[i, 1] - vel[i, 1] * s
                if update_anchor:
                    S[S_ANCHOR + 3 * i] = ax_
                    S[S_ANCHOR + 3 * i + 1] = ay_
                    S[S_ANCHOR + 3 * i + 2] = 0.0
                    S[S_ASET + i] = 1.0
                lam[i, 0] = -S[S_K] * (pos[i, 0] - ax_) - S[S_D] * vel[i, 0]
                lam[i, 1] = -S[S_K + 1] * (pos[i, 1] - ay_) - S[S_D + 1] * vel[i, 1]
                lam[i, 2] = -S[S_K + 2] * pos[i, 2] - S[S_D + 2] * vel[i, 2]
            else:
                for r in range(3):
                    lam[i, r] = (-S[S_K + r] * (pos[i, r] - S[S_ANCHOR + 3 * i + r])
                                 - S[S_D + r] * vel[i, r])
        else:
            for r in range(3):
                lam[i, r] = 0.0


@numba.njit(cache=True)
def work_views(W):
    """The layout of the float64 work array W (length W_LEN): link rotations Rs (15x3x3),
    origins (15x3) and joint axes (15x3); tip positions, velocities and forces (4x3 each);
    tip Jacobians J (4x3x15). One definition, so every kernel reads the same layout."""
    return (W[0:135].reshape((NQ, 3, 3)), W[135:180].reshape((NQ, 3)), W[180:225].reshape((NQ, 3)),
            W[225:237].reshape((NTIP, 3)), W[237:249].reshape((NTIP, 3)), W[249:261].reshape((NTIP, 3)),
            W[261:261 + NTIP * 3 * NQ].reshape((NTIP, 3, NQ)))


@numba.njit(cache=True, inline="always")
def _f64_at(addr, off, shape):
    return numba.carray(as_voidptr(addr + 8 * off), shape, np.float64)


@numba.njit(cache=True, inline="always")
def work_views_at(aW):
    """:func:`work_views` of a work array given by its address (numba's reshape costs ~80 ns a
    view; carray at an address costs nothing): Rs, os_, axes, pos, vel, lam, J."""
    return (_f64_at(aW, 0, (NQ, 3, 3)), _f64_at(aW, 135, (NQ, 3)), _f64_at(aW, 180, (NQ, 3)),
            _f64_at(aW, 225, (NTIP, 3)), _f64_at(aW, 237, (NTIP, 3)), _f64_at(aW, 249, (NTIP, 3)),
            _f64_at(aW, 261, (NTIP, 3, NQ)))


@numba.njit(cache=True, inline="always")
def pd_force(q, qt, S, k):
    """Eq. (4) (limbs) / Eq. (A6) (waist) on coordinate k in Exudyn's arithmetic and order
    (CObjectKinematicTree: f_PD = P (u_o - q) + D (v_o - q_t), v_o = 0): the two terms, to be
    subtracted from the left-hand side one after the other as Exudyn does. Root gains are 0."""
    return S[S_KP + k] * (S[S_QREF + k] - q[k]), S[S_KD + k] * (0.0 - qt[k])


@numba.njit(cache=True)
def contact_generalized_force(q, qt, I, G, S, Rs, os_, axes, pos, vel, lam, J, out, have_frames):
    """Eqs. (A8), (A9) at one evaluation (q, q_t): out = sum_i J_i^T lambda_i, the anchor rule of
    :func:`contact_forces` applied at this evaluation. Returns 1 if some lambda_i != 0, else 0
    (then out is all zero). ``have_frames``: Rs, os_, axes already hold frames(q) (the twin
    computes them for its dynamics); else they are computed here. Contact off: out = 0."""
    for k in range(NQ):
        out[k] = 0.0
    if S[S_CONTACT_ON] <= 0.5:
        return 0
    if not have_frames:
        frames(q, I, G, Rs, os_, axes)
    for i in range(NTIP):
        tip_position(I, G, Rs, os_, pos, i)
        # a tip above the ground has no force: its Jacobian and velocity are not needed
        # (contact_forces reads vel[i] only at z <= 0; J_i^T lambda_i only for lambda_i != 0)
        if pos[i, 2] <= 0.0:
            tip_jacobian_velocity(qt, I, os_, axes, pos, vel, J, i)
    contact_forces(pos, vel, S, True, lam)
    any_force = 0
    # Eq. (A9) in minimal coordinates: Q = J^T lambda
    for i in range(NTIP):
        if lam[i, 0] != 0.0 or lam[i, 1] != 0.0 or lam[i, 2] != 0.0:
            any_force = 1
            for k in range(NQ):
                out[k] += J[i, 0, k] * lam[i, 0] + J[i, 1, k] * lam[i, 1] + J[i, 2, k] * lam[i, 2]
    return any_force


@numba.njit(cache=True)
def contact_generalized_force_w(q, qt, I, G, S, W, out):
    """:func:`contact_generalized_force` on a work array W (tests, diagnostics)."""
    Rs, os_, axes, pos, vel, lam, J = work_views(W)
    return contact_generalized_force(q, qt, I, G, S, Rs, os_, axes, pos, vel, lam, J, out, False)


W_LEN = 261 + NTIP * 3 * NQ


@numba.njit(cache=True)
def end_of_step_v(q, qt, I, G, S, Rs, os_, axes, pos, vel, lam, J, Y, C):
    """After a completed step: release the anchors of tips above ground and fill the flat
    output array Y (Y_* layout) and the contact flags C. Returns 0 if fine, 1 NaN, 2 fall (lowest
    hip / front COM / waist below fall_height, contact on), 3 diverged (finite blow-up)."""
    status = 0
    for k in range(NQ):
        if not (np.isfinite(q[k]) and np.isfinite(qt[k])):
            status = 1
    if status == 1:
        return 1
    # blow-up that is still finite: positions beyond 1 km or rates beyond 1e4 (m or rad)/s
    for k in range(NQ):
        if abs(q[k]) > 1e3 or abs(qt[k]) > 1e4:
            return 3
    tip_kinematics(q, qt, I, G, Rs, os_, axes, pos, vel, J)
    # ground force at the end-of-step state, with the anchors used during the step
    contact_forces(pos, vel, S, False, lam)
    for i in range(NTIP):
        if pos[i, 2] > 0.0:
            S[S_ASET + i] = 0.0
    for k in range(NQ):
        Y[Y_Q + k] = q[k]
        Y[Y_QT + k] = qt[k]
    for i in range(NTIP):
        c = 1.0 if (pos[i, 2] <= 0.0 and S[S_CONTACT_ON] > 0.5) else 0.0
        Y[Y_CONTACT + i] = c
        C[i] = 1 if c > 0.5 else 0
        for r in range(3):
            Y[Y_TIP + 3 * i + r] = pos[i, r]
            Y[Y_GRF + 3 * i + r] = lam[i, r]
        hl = I[2 * NQ + NTIP + i]
        Y[Y_HIP_Z + i] = os_[hl, 2]
        if c > 0.5 and S[S_ASET + i] > 0.5:
            dx = pos[i, 0] - S[S_ANCHOR + 3 * i]
            dy = pos[i, 1] - S[S_ANCHOR + 3 * i + 1]
            Y[Y_SLIP + i] = np.sqrt(dx * dx + dy * dy)
        else:
            Y[Y_SLIP + i] = 0.0
    Y[Y_VX] = qt[0]
    Y[Y_WAIST_Z] = os_[6, 2]
    if S[S_CONTACT_ON] > 0.5 and lowest_point(Y) < S[S_FALL]:
        return 2
    return 0


@numba.njit(cache=True)
def end_of_step(q, qt, I, G, S, W, Y, C):
    """:func:`end_of_step_v` on a work array W."""
    Rs, os_, axes, pos, vel, lam, J = work_views(W)
    return end_of_step_v(q, qt, I, G, S, Rs, os_, axes, pos, vel, lam, J, Y, C)


@numba.njit(cache=True)
def lowest_point(Y) -> float:
    """The lowest of the four hips, the front-body COM and the waist joint (the fall test)."""
    return min(Y[Y_HIP_Z], Y[Y_HIP_Z + 1], Y[Y_HIP_Z + 2], Y[Y_HIP_Z + 3], Y[Y_Q + 2], Y[Y_WAIST_Z])


@numba.njit(cache=True)
def energy(q, qt, I, G, COM, MASS, INERTIA, gvec, S, W):
    """Kinetic + gravitational + PD-spring energy (contact excluded), for tests.

    COM (15x3) link COM in link frame, MASS (15), INERTIA (15x3x3) about COM in
    link frame.  PD springs: 0.5 kappa (q - q_ref)^2 (conservative when sigma = 0)."""
    Rs, os_, axes = work_views(W)[:3]
    frames(q, I, G, Rs, os_, axes)
    # link angular velocity and COM velocity by chain accumulation
    om = np.zeros((NQ, 3))
    vo = np.zeros((NQ, 3))  # velocity of frame origin
    E = 0.0
    for k in range(NQ):
        p = I[NQ + k]
        if p < 0:
            w = np.zeros(3)
            v = np.zeros(3)
        else:
            w = om[p].copy()
            d = os_[k] - os_[p]
            v = vo[p] + np.cross(om[p], d)
        if I[k] < 3:
            v = v + axes[k] * qt[k]
        else:
            w = w + axes[k] * qt[k]
        om[k] = w
        vo[k] = v
        m = MASS[k]
        rc = np.zeros(3)
        for r in range(3):
            for c in range(3):
                rc[r] += Rs[k, r, c] * COM[k, c]
        vc = v + np.cross(w, rc)
        # omega in link coordinates: wl = R^T w
        wl = np.zeros(3)
        for c in range(3):
            for r in range(3):
                wl[c] += Rs[k, r, c] * w[r]
        rot = 0.0
        for r in range(3):
            for c in range(3):
                rot += wl[r] * INERTIA[k, r, c] * wl[c]
        E += 0.5 * m * (vc[0] ** 2 + vc[1] ** 2 + vc[2] ** 2) + 0.5 * rot
        for r in range(3):
            E -= m * gvec[r] * (os_[k, r] + rc[r])
    for k in range(NQ):
        E += 0.5 * S[S_KP + k] * (q[k] - S[S_QREF + k]) ** 2
    return E
