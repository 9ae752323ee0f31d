"""The waist's natural frequency on the standing body with feet anchored (kappa0_mode = 3).

Eq. (8) sets κ_w = κ0 (2πf)², so f is the natural frequency of the waist spring exactly when κ0 is
the inertia the waist rocks. The paper's Discussion explains the stiffness-speed equivalence by "the
natural frequency of the body mechanical system" competing with the stride frequency. On the ground
the halves do not roll freely about the waist axis: their feet are held by the contact (Eq. A8) and
their legs by the PD joints (Eq. 4). This module linearises the standing body with some feet
anchored where they stand,

    M(q0) q̈ + (H0 + κ_w e_w e_wᵀ) q = 0,   H0 = ∂²V/∂q² at q0 (gravity, leg PD springs, contact springs),

and follows its waist mode (the mode with the largest share of its potential energy in the waist
spring) as κ_w changes. What it shows (the default body, tests/test_body_unit.py):

* with all four feet anchored the waist is locked: its mode is a 155 Hz leg mode that κ_w hardly
  moves; the waist spring acts only when some feet are off the ground;
* with one diagonal pair anchored (a trot's support) there is a clean waist mode, rocking on the
  diagonal: 1.7 Hz with no waist spring (gravity), ω² = ω_g² + κ_w / I_diag. Its inertia I_diag,
  the slope dκ_w/dω² over the paper's f range (2.0 to 3.2 Hz), is kappa0_mode 3's κ0: then f is the
  natural frequency of the waist spring on the body as it trots (the gravity part comes on top).

M comes from the body's own kinetic energy (TreeData.mass_matrix), V from its own potential
energy kernel (kernels.energy: gravity and PD springs) plus the anchored contact springs
½ Σ_i (r_i − r_i*)ᵀ K_TL (r_i − r_i*) at the standing tips; H0 by central differences.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernels as K
from .tree import IDX_WAIST, NQ

#: the relative step of the finite differences of the potential (rad or m)
_FD_STEP = 1e-5


#: the feet of the trot's support: right fore and left hind (limbs 1 and 4)
DIAGONAL = (0, 3)
#: the f range (Hz) of the paper's Figs. 5 and 7, over which I_diag is the slope dκ_w/dω²
F_RANGE = (2.0, 3.2)


def _potential(td, S: np.ndarray, q: np.ndarray, anchors: np.ndarray, K_TL: np.ndarray,
               feet: tuple[int, ...]) -> float:
    """Gravity, PD springs (S, the waist's excluded) and the anchored springs of ``feet`` at q (J)."""
    W = np.zeros(K.W_LEN)
    V = K.energy(q, np.zeros(NQ), td.I, td.G, td.com, td.mass, td.inertia, td.gvec, S, W)
    Rs, os_, axes, pos = K.work_views(W)[:4]
    K.frames(q, td.I, td.G, Rs, os_, axes)
    for i in feet:
        K.tip_position(td.I, td.G, Rs, os_, pos, i)
        d = pos[i] - anchors[i]
        V += 0.5 * float(np.sum(K_TL * d * d))
    return V


def standing_tips(td, q0: np.ndarray) -> np.ndarray:
    """World positions of the four tips at q0 (m): where the feet are anchored."""
    W = np.zeros(K.W_LEN)
    Rs, os_, axes, pos = K.work_views(W)[:4]
    K.frames(q0, td.I, td.G, Rs, os_, axes)
    for i in range(4):
        K.tip_position(td.I, td.G, Rs, os_, pos, i)
    return pos.copy()


class AnchoredWaist:
    """The linearised standing body with ``feet`` (0-based limbs) anchored: its waist mode."""

    def __init__(self, td, q0: np.ndarray, S: np.ndarray, K_TL: tuple[float, float, float],
                 feet: tuple[int, ...] = DIAGONAL):
        S = np.array(S, dtype=np.float64)
        S[K.S_KP + IDX_WAIST] = 0.0        # the waist spring is the unknown
        anchors = standing_tips(td, q0)
        k = np.asarray(K_TL, dtype=np.float64)
        self.feet = tuple(feet)
        V = lambda q: _potential(td, S, q, anchors, k, self.feet)  # noqa: E731
        H = np.zeros((NQ, NQ))
        e = np.eye(NQ) * _FD_STEP
        v0 = V(q0)
        for a in range(NQ):
            for b in range(a, NQ):
                if a == b:
                    H[a, a] = (V(q0 + e[a]) - 2 * v0 + V(q0 - e[a])) / _FD_STEP ** 2
                else:
                    H[a, b] = H[b, a] = (V(q0 + e[a] + e[b]) - V(q0 + e[a] - e[b]) - V(q0 - e[a] + e[b])
                                         + V(q0 - e[a] - e[b])) / (4 * _FD_STEP ** 2)
        self.H0, self.M = H, td.mass_matrix(q0)
        self._cache: dict[float, float] = {}

    def waist_mode(self, kappa_w: float) -> tuple[float, np.ndarray]:
        """(ω in rad/s, mode shape) of the waist-dominated mode at waist stiffness κ_w (N m/rad)."""
        H = self.H0.copy()
        H[IDX_WAIST, IDX_WAIST] += kappa_w
        Lc = np.linalg.cholesky(self.M)
        Li = np.linalg.inv(Lc)
        lam, Y = np.linalg.eigh(Li @ H @ Li.T)
        X = Li.T @ Y                                     # M-normalised mode shapes
        # the waist spring's share of each mode's potential energy, κ_w x_w² / λ (x M-normalised): the
        # mode the waist spring holds up (argmax of x_w² / λ, which does not depend on κ_w's scale)
        share = X[IDX_WAIST] ** 2 / np.maximum(lam, 1e-12)
        k = int(np.argmax(share))
        return math.sqrt(max(lam[k], 0.0)), X[:, k]

    def kappa_w(self, f: float) -> float:
        """κ_w (N m/rad) whose waist mode has natural frequency f (Hz), by bisection on log κ_w."""
        f = float(f)
        if f in self._cache:
            return self._cache[f]
        target = 2 * math.pi * f
        lo, hi = 1e-8, 1e4
        if self.waist_mode(hi)[0] < target or self.waist_mode(lo)[0] > target:
            raise ValueError(f"no waist stiffness in [{lo:g}, {hi:g}] N m/rad gives a waist mode at {f:g} Hz "
                             f"with the feet anchored")
        for _ in range(80):
            mid = math.sqrt(lo * hi)
            if self.waist_mode(mid)[0] < target:
                lo = mid
            else:
                hi = mid
        self._cache[f] = math.sqrt(lo * hi)
        return self._cache[f]

    def inertia(self, f_range: tuple[float, float] = F_RANGE) -> float:
        """The waist mode's rocking inertia (kg m²): dκ_w/dω² between the ends of ``f_range`` (Hz)."""
        (f1, f2) = f_range
        return (self.kappa_w(f2) - self.kappa_w(f1)) / ((2 * math.pi * f2) ** 2 - (2 * math.pi * f1) ** 2)

    def gravity_frequency(self) -> float:
        """The waist mode's frequency with no waist spring (Hz): gravity alone rocks it."""
        return self.waist_mode(0.0)[0] / (2 * math.pi)
