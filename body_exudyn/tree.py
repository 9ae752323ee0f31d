"""The body's tree as numpy arrays: geometry, mass properties, the packed kernel layout (I, G), the
mass matrix M(q) and the waist's effective inertia (Eq. 8). No Exudyn here: both bodies
(body_exudyn's Exudyn model and body_numba's compiled twin) build on this.

Tree (joint k = link k; q[k] is joint k's coordinate):

====  =========  ======  ==========================================================
 k    type       parent  meaning
====  =========  ======  ==========================================================
 0-2  Prismatic  -1,0,1  x1, x2, x3: front-body COM position r0 (Eq. A7)
 3    RevoluteZ  2       euler_3 = yaw   psi
 4    RevoluteX  3       euler_1 = roll  phi
 5    RevoluteY  4       euler_2 = pitch theta; link 5 = front body (origin at its COM)
 6    RevoluteX  5       theta_w, waist roll; link 6 = rear body (origin on the waist axis)
 7,8  RevY,RevY  5,7     limb 1 (RF) joint 1 (hip), joint 2 (knee)
 9,10            5,9     limb 2 (LF)
 11,12           6,11    limb 3 (RH)
 13,14           6,13    limb 4 (LH)
====  =========  ======  ==========================================================
"""
from __future__ import annotations

import numpy as np

from . import kernels as K
from .params import BodyParams

NQ = 15
IDX_WAIST = 6
LIMB_JOINT = {(1, 1): 7, (1, 2): 8, (2, 1): 9, (2, 2): 10,
              (3, 1): 11, (3, 2): 12, (4, 1): 13, (4, 2): 14}
TIP_LINK = (8, 10, 12, 14)
HIP_LINK = (7, 9, 11, 13)


def _box_inertia(m, a, b, c):
    return np.diag([m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12])


def _cyl_inertia(m, r, l):
    """Solid cylinder along the link's z axis."""
    t = m * (3 * r * r + l * l) / 12
    return np.diag([t, t, m * r * r / 2])


class TreeData:
    """Geometry of the tree as numpy arrays (for Exudyn and for the numba kernels)."""

    def __init__(self, p: BodyParams):
        L, Wd = p.body_length, p.body_width
        jt = [0, 1, 2, 5, 3, 4, 3] + [4] * 8
        parent = [-1, 0, 1, 2, 3, 4, 5, 5, 7, 5, 9, 6, 11, 6, 13]
        off = np.zeros((NQ, 3))
        com = np.zeros((NQ, 3))
        mass = np.zeros(NQ)
        inertia = np.zeros((NQ, 3, 3))
        # front body: link 5, origin at its COM
        mass[5] = p.m_body
        inertia[5] = _box_inertia(p.m_body, L, Wd, p.body_height)
        # waist joint on the body axis at the rear face of the front body (Sec. II A, Fig. 1)
        off[6] = (-L / 2, 0.0, p.waist_z)
        mass[6] = p.m_body
        com[6] = (-L / 2, 0.0, -p.waist_z)          # rear-body COM, 5 cm behind the waist
        inertia[6] = _box_inertia(p.m_body, L, Wd, p.body_height)
        # hips (r_FB^i, r_RB^i of Eq. A7, no values in the paper): at the outer corners, the front corners
        # of the front body and the rear corners of the rear body (hip_x_mode 0), or beside each half's
        # COM (hip_x_mode 1: front body x = 0, rear body x = -L/2 from the waist)
        xf, xr = (L / 2, -L) if p.hip_x_mode == 0.0 else (0.0, -L / 2)
        hips = {1: (xf, -Wd / 2, p.hip_z), 2: (xf, Wd / 2, p.hip_z),
                3: (xr, -Wd / 2, p.hip_z - p.waist_z), 4: (xr, Wd / 2, p.hip_z - p.waist_z)}
        for i in (1, 2, 3, 4):
            ku, kl = LIMB_JOINT[(i, 1)], LIMB_JOINT[(i, 2)]
            off[ku] = hips[i]
            off[kl] = (0.0, 0.0, -p.l_upper)
            mass[ku], mass[kl] = p.m_upper, p.m_lower
            com[ku] = (0.0, 0.0, -p.l_upper / 2)
            com[kl] = (0.0, 0.0, -p.l_lower / 2)
            inertia[ku] = _cyl_inertia(p.m_upper, p.link_radius, p.l_upper)
            inertia[kl] = _cyl_inertia(p.m_lower, p.link_radius, p.l_lower)
        self.jt = np.array(jt, dtype=np.int64)
        self.parent = np.array(parent, dtype=np.int64)
        self.off, self.com, self.mass, self.inertia = off, com, mass, inertia
        # the two halves that the waist joint separates (bodies with their legs)
        self.front_links = [5] + [LIMB_JOINT[(i, j)] for i in (1, 2) for j in (1, 2)]
        self.rear_links = [6] + [LIMB_JOINT[(i, j)] for i in (3, 4) for j in (1, 2)]
        self.tip_local = np.array([[0.0, 0.0, -p.l_lower]] * 4)
        self.I = np.concatenate([self.jt, self.parent, np.array(TIP_LINK), np.array(HIP_LINK)]).astype(np.int64)
        self.G = np.zeros(K.G_LEN)
        self.G[K.G_OFF:K.G_OFF + 45] = off.ravel()
        self.G[K.G_TIP:K.G_TIP + 12] = self.tip_local.ravel()
        self.gvec = np.array([0.0, 0.0, -p.gravity])
        self.total_mass = float(mass.sum())

    # ---- mass properties -------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) from the kinetic energy T = 1/2 qt^T M qt (polarization), gravity/springs off."""
        W = np.zeros(K.W_LEN)
        S0 = np.zeros(K.S_LEN)
        g0 = np.zeros(3)
        T = lambda v: K.energy(q, v, self.I, self.G, self.com, self.mass, self.inertia, g0, S0, W)  # noqa: E731
        M = np.zeros((NQ, NQ))
        e = np.eye(NQ)
        Tii = [T(e[i]) for i in range(NQ)]
        for i in range(NQ):
            M[i, i] = 2 * Tii[i]
            for j in range(i):
                M[i, j] = M[j, i] = T(e[i] + e[j]) - Tii[i] - Tii[j]
        return M

    def waist_inertias(self, q: np.ndarray) -> dict:
        """Roll inertias of the two halves (legs locked at q) about the waist axis.

        kappa0 = 1 / (M_sub^-1)_ww, M_sub = M(q) restricted to the 6 root coordinates and the
        waist (legs locked): the exact effective inertia of the free-free waist roll mode, so that
        with kappa_w = kappa0 (2 pi f)^2 (Eq. 8) the two-body roll mode has natural frequency f.
        I_red = I_f I_r / (I_f + I_r) (inertias about the waist axis) is reported for comparison;
        the two differ because the half COMs lie off the axis (roll couples with sideways motion)."""
        M = self.mass_matrix(q)
        sub = list(range(7))
        Ms = M[np.ix_(sub, sub)]
        kappa0 = 1.0 / np.linalg.inv(Ms)[IDX_WAIST, IDX_WAIST]
        # inertia of each half about the waist axis line, from link KE with unit roll rates
        I_r = M[IDX_WAIST, IDX_WAIST]   # rear half rotating about the waist axis, front fixed
        # front half: rotate the front half about the same axis line with the rear half fixed:
        # coordinates: roll rate 1 about x through the waist point => root velocity + roll, waist -1
        Wk = np.zeros(K.W_LEN)
        Rs, os_, ax = K.work_views(Wk)[:3]
        K.frames(q, self.I, self.G, Rs, os_, ax)
        w_pt = os_[IDX_WAIST]
        c = os_[5]
        v = np.zeros(NQ)
        # omega = e_x (at q = 0: roll coordinate 4 is about world x); v_com = e_x x (c - w_pt)
        v[4] = 1.0
        v[0:3] = np.cross([1.0, 0, 0], c - w_pt)
        v[IDX_WAIST] = -1.0
        I_f = float(v @ M @ v)
        # Each half rocking on its feet: roll inertia about the ground line under the body axis
        # (world x axis at y = 0, z = 0), I = sum over links of I_xx,com + m (y^2 + z^2).
        halves = {"front": self.front_links, "rear": self.rear_links}
        I_g = {}
        for h, links in halves.items():
            tot = 0.0
            for k in links:
                c = os_[k] + Rs[k] @ self.com[k]
                Iw = Rs[k] @ self.inertia[k] @ Rs[k].T
                tot += Iw[0, 0] + self.mass[k] * (c[1] ** 2 + c[2] ** 2)
            I_g[h] = tot
        return {"kappa0": float(kappa0), "I_front_axis": I_f, "I_rear_axis": float(I_r),
                "I_red": I_f * I_r / (I_f + I_r), "I_front_ground": I_g["front"], "I_rear_ground": I_g["rear"],
                "kappa0_ground": I_g["front"] * I_g["rear"] / (I_g["front"] + I_g["rear"])}
