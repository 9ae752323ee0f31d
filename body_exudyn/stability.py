"""Stability of the held contact (contact_mode "step"): the bound and the check.

In contact mode "step" the contact force of Eq. (A8), lambda = -K_TL (r - r*) - D_TL rdot, is
evaluated once per step at the step's start state and held over the step's 4 RK stages (a
zero-order hold of h). For one contact direction with effective mass m (the tip's inertia in that
direction, 1 / (J M^-1 J^T)), a held linear force and RK4 exact for the free motion under a
constant force give the map x+ = x + h v + h^2/(2m) F, v+ = v + h/m F, F = -K x - D v, whose
eigenvalues lie inside the unit circle if and only if

    K h / 2 < D      (the hold of a spring adds energy: D must remove it) and
    D h / m < 2      (the damper, applied late, overshoots on a light tip).

With several tips in contact, m is replaced by the eigen-directions of the tips' inverse inertia
Lambda^-1 = J M^-1 J^T (12 x 12 for four tips): rho = h * lambda_max(D^1/2 Lambda^-1 D^1/2) < 2.
The body evaluates rho at its standing posture with all four tips in contact (an upper bound for any
subset of tips in contact: the eigenvalues of a principal submatrix interlace). Measured
(docs/body.md, Contact modes): the standing body pressed into the ground is stable at rho = 1.99
and diverges at rho = 2.05 (D_TL_x/y raised) and 2.05 (m_lower lowered); the postures of the quick
trot and Fig. 5 studies change rho by at most 1.4 %. The check refuses rho > RHO_MAX = 1.5: a 25 %
margin, and the discrete mode of the hold, 1 - rho for a single direction, then still decays by
at least half per step instead of alternating. The spring condition was seen too: K_TL_z = 3e6 N/m
with D_TL_z = 0 or 20 N s/m makes the held feet chatter (bounded only by lift-off); at 150 N s/m
(= K h / 2) they stand still.
"""
from __future__ import annotations

import numpy as np

from . import kernels as K
from .params import BodyParams
from .tree import NQ, TreeData

#: the largest rho = h lambda_max(D^1/2 J M^-1 J^T D^1/2) accepted at the standing posture (unstable at 2)
RHO_MAX = 1.5
#: the parameters the check depends on that may change between steps
HOLD_PARAMETERS = ("K_TL_x", "K_TL_y", "K_TL_z", "D_TL_x", "D_TL_y", "D_TL_z", "contact_on")


def tip_jacobians(td: TreeData, q: np.ndarray) -> np.ndarray:
    """The four tips' Jacobians stacked, 12 x 15 (rows tip 1 x, y, z, tip 2 x, ...), world frame."""
    W = np.zeros(K.W_LEN)
    Rs, os_, axes, pos, vel, lam, J = K.work_views(W)
    K.tip_kinematics(np.asarray(q, float), np.zeros(NQ), td.I, td.G, Rs, os_, axes, pos, vel, J)
    return J.reshape(12, NQ).copy()


def hold_figures(p: BodyParams, td: TreeData, q: np.ndarray, h: float) -> dict:
    """rho (the damping figure), the effective masses of each tip direction (kg) and the spring
    margin min_c (D_c - K_c h / 2) (N s/m), at posture q with all four tips in contact."""
    M = td.mass_matrix(np.asarray(q, float))
    J = tip_jacobians(td, q)
    lam_inv = J @ np.linalg.solve(M, J.T)                      # Lambda^-1, 12 x 12
    d = np.tile([p.D_TL_x, p.D_TL_y, p.D_TL_z], 4)
    ds = np.sqrt(d)
    rho = h * float(np.linalg.eigvalsh(ds[:, None] * lam_inv * ds[None, :]).max())
    m_eff = 1.0 / np.diag(lam_inv)                               # per tip direction, the others free
    spring = min(p.D_TL_x - p.K_TL_x * h / 2, p.D_TL_y - p.K_TL_y * h / 2, p.D_TL_z - p.K_TL_z * h / 2)
    return {"rho": rho, "m_eff": m_eff.reshape(4, 3), "spring_margin": spring}


def check_hold(p: BodyParams, td: TreeData, q: np.ndarray, h: float) -> str | None:
    """A message naming the parameters if the held contact is outside its stability bound, else None."""
    f = hold_figures(p, td, q, h)
    if f["spring_margin"] <= 0.0:
        bad = [f"D_TL_{c} = {getattr(p, 'D_TL_' + c)} <= K_TL_{c} h / 2 = {getattr(p, 'K_TL_' + c) * h / 2:.4g}"
               for c in "xyz" if getattr(p, "D_TL_" + c) <= getattr(p, "K_TL_" + c) * h / 2]
        return ("contact_mode 'step' (contact held over the step) is unstable: " + "; ".join(bad)
                + f" N s/m at h = {h} s (the held spring adds energy); raise D_TL or use contact_mode 'stage'")
    if f["rho"] > RHO_MAX:
        m = f["m_eff"]
        return (f"contact_mode 'step' (contact held over the step) is outside its stability bound: "
                f"h * D_TL / m_eff = {f['rho']:.3g} > {RHO_MAX} for D_TL_x/y/z = {p.D_TL_x}/{p.D_TL_y}/{p.D_TL_z} "
                f"N s/m, h = {h} s and the tips' effective masses (m_lower = {p.m_lower} kg, m_upper = "
                f"{p.m_upper} kg: lightest tip direction {m.min():.4g} kg); lower D_TL_*, make the legs heavier, "
                f"or use contact_mode 'stage'")
    return None
