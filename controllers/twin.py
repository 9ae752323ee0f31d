"""Readable Python twin of the PhaseResetCPG FMU (src/model.c).

Aoi, Yamashita & Tsuchiya, PRE 83, 061909 (2011), Sec. II B:

* Eq. 2  dphi_i/dt = omega + g1_i + g2_i
* Eq. 3  omega = 2 pi / (T_sw + T_st), beta = T_st / (T_sw + T_st), phi_AEP = 2 pi (1 - beta)
* Eq. 6  g1_i = -sum_j K_ij sin(phi_i - phi_j - Delta*_ij)
* Eq. 7  g2_i: at landing phi_i jumps from phi_land to phi_AEP
* Eq. 9  Delta*_12 = Delta*_34 = pi
* Fig. 3 swing curve PEP -> AEP, stance line LP -> PEP; Eq. 4's targets theta*_ij(phi_i)
  by two-link inverse kinematics.

The arithmetic is the C code's, operation for operation, in IEEE double with the
C library's sin/cos/acos/atan2 (Python's ``math``), so the FMU and the twin agree to
round-off (the tests ask for 1e-12). numpy holds the public arrays. See docs/cpg.md.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from . import variables as V

N = V.N_LIMBS
PI = 3.14159265358979323846
TWO_PI = 2.0 * PI
STANCE, SWING, LATE = 0, 1, 2
LP_COMMANDED, LP_MEASURED = 0, 1                     # landing_position
LATE_VERTICAL, LATE_CLOSED_CURVE, LATE_HOLD = 0, 1, 2  # late_foot


def wrap_2pi(phi: float) -> float:
    w = math.fmod(phi, TWO_PI)
    if w < 0.0:
        w += TWO_PI
    if w >= TWO_PI:
        w = 0.0
    return w


class ParameterError(ValueError):
    """A parameter value the model cannot use; the message names the parameter."""


class PhaseResetCPGTwin:
    """Same parameters (by FMU name), same step semantics as the FMU.

    >>> cpg = PhaseResetCPGTwin(step_size=1e-4, T_st=0.3)
    >>> cpg.step([False, False, False, False])   # one communication step
    >>> cpg.phase, cpg.theta_ref                  # numpy arrays (4,), (4, 2)
    """

    def __init__(self, step_size: float = 1e-4, **parameters: float):
        self.h = float(step_size)
        self.p: dict[str, float] = {k: (float(v) if V.BY_NAME[k].type == "Real" else int(v))
                                    for k, v in V.PARAMETER_DEFAULTS.items()}
        for k, v in parameters.items():
            if k not in self.p:
                raise KeyError(f"unknown parameter {k!r}")
            self.p[k] = float(v) if V.BY_NAME[k].type == "Real" else int(v)
        self._unpack()
        self.check_parameters()
        self._initialize()

    # ---------- parameters ----------
    def _unpack(self) -> None:
        p = self.p
        self.K = [[p[f"K_{i}_{j}"] for j in range(1, 5)] for i in range(1, 5)]
        self.Delta = [[p[f"Delta_{i}_{j}"] for j in range(1, 5)] for i in range(1, 5)]
        # the contract's clamp terms on the pairs 1-3, 3-1, 2-4, 4-2 (model.c: coupling)
        kc, dc = p["clamp_gain"], p["clamp_delta_13"]
        self.C = [[0.0] * N for _ in range(N)]
        self.Dc = [[0.0] * N for _ in range(N)]
        if kc != 0.0:
            for i, j, sign in ((0, 2, 1.0), (2, 0, -1.0), (1, 3, 1.0), (3, 1, -1.0)):
                self.C[i][j], self.Dc[i][j] = kc, sign * dc
        self.knee = [p["knee_dir_fore"], p["knee_dir_fore"], p["knee_dir_hind"], p["knee_dir_hind"]]

    def check_parameters(self) -> None:
        """Raise ParameterError naming the first bad parameter (same rules as cpg_check_parameters)."""
        p = self.p
        fin = math.isfinite
        if not (p["T_sw"] > 0.0 and fin(p["T_sw"])):
            raise ParameterError(f"T_sw = {p['T_sw']} s must be > 0 (Eq. 3)")
        if not (p["T_st"] > 0.0 and fin(p["T_st"])):
            raise ParameterError(f"T_st = {p['T_st']} s must be > 0 (Eq. 3)")
        if not (p["D"] >= 0.0 and fin(p["D"])):
            raise ParameterError(f"D = {p['D']} m must be >= 0")
        for i in range(1, 5):
            for j in range(1, 5):
                k = p[f"K_{i}_{j}"]
                if not (k >= 0.0 and fin(k)):
                    raise ParameterError(f"K_{i}_{j} = {k} 1/s must be finite and >= 0 (Eq. 6)")
                if not fin(p[f"Delta_{i}_{j}"]):
                    raise ParameterError(f"Delta_{i}_{j} must be finite")
        if not (p["ramp_time"] >= 0.0 and fin(p["ramp_time"])):
            raise ParameterError("ramp_time must be >= 0")
        for n in ("l1", "l2"):
            if not (p[n] > 0.0 and fin(p[n])):
                raise ParameterError(f"{n} must be > 0")
        if not (0.0 < p["reach_fraction"] <= 1.0):
            raise ParameterError("reach_fraction must be in (0, 1]")
        if not (p["hip_height"] > 0.0 and fin(p["hip_height"])):
            raise ParameterError("hip_height must be > 0")
        if not (p["swing_height"] >= 0.0 and fin(p["swing_height"])):
            raise ParameterError("swing_height must be >= 0")
        if not (p["hip_height"] - p["swing_height"] > abs(p["l1"] - p["l2"])):
            raise ParameterError("swing_height: the swing apex must stay more than |l1 - l2| below the hip")
        for n in ("x_offset", "x_offset_fore", "x_offset_hind"):
            if not fin(p[n]):
                raise ParameterError(f"{n} must be finite")
        r_max = p["reach_fraction"] * (p["l1"] + p["l2"])
        for i in (0, 2):
            x_far = abs(self.x_offset(i)) + 0.5 * p["D"]
            r_far = math.sqrt(x_far * x_far + p["hip_height"] * p["hip_height"])
            if r_far > r_max:
                raise ParameterError(f"D = {p['D']} m, hip_height = {p['hip_height']} m: stance-line end "
                                     f"{r_far} m from the hip is beyond the reach {r_max} m")
        if not (p["descent_rate"] >= 0.0 and fin(p["descent_rate"])):
            raise ParameterError("descent_rate must be >= 0")
        if not (p["debounce_time"] >= 0.0 and fin(p["debounce_time"])):
            raise ParameterError("debounce_time must be >= 0")
        if not (0.0 <= p["arm_fraction"] <= 1.0):
            raise ParameterError("arm_fraction must be in [0, 1]")
        for i in range(1, 5):
            if not (0.0 <= p[f"phi0_{i}"] < TWO_PI):
                raise ParameterError(f"phi0_{i} must be in [0, 2pi)")
        if not (p["internal_step"] >= 0.0 and fin(p["internal_step"])):
            raise ParameterError("internal_step must be >= 0")
        for n in ("knee_dir_fore", "knee_dir_hind"):
            if p[n] not in (1, -1):
                raise ParameterError(f"{n} must be +1 or -1")
        if p["landing_position"] not in (LP_COMMANDED, LP_MEASURED):
            raise ParameterError("landing_position must be 0 (the commanded tip) or 1 (the measured tip)")
        if p["late_foot"] not in (LATE_VERTICAL, LATE_CLOSED_CURVE, LATE_HOLD):
            raise ParameterError("late_foot must be 0 (vertical descent), 1 (the closed curve) or 2 (held at the AEP)")

    def set_parameter(self, name: str, value: float) -> None:
        """Change a tunable parameter between steps (like fmi2SetReal in stepComplete)."""
        if name not in V.TUNABLE:
            raise ParameterError(f"{name} is not a tunable parameter")
        old = self.p[name]
        self.p[name] = float(value)
        self._unpack()
        try:
            self.check_parameters()
        except ParameterError:
            self.p[name] = old
            self._unpack()
            raise
        self._update_outputs()

    def x_offset(self, i: int) -> float:
        """The forward shift of limb i's stance-line centre (model.c: x_offset)."""
        p = self.p
        return p["x_offset"] + (p["x_offset_fore"] if i < 2 else p["x_offset_hind"])

    # ---------- Eq. 3 ----------
    def omega(self) -> float:
        return TWO_PI / (self.p["T_sw"] + self.p["T_st"])

    def phi_aep(self) -> float:
        beta = self.p["T_st"] / (self.p["T_sw"] + self.p["T_st"])
        return TWO_PI * (1.0 - beta)

    def elapsed(self) -> float:
        """Elapsed time, s: the step count times h (never accumulated)."""
        return 0.0 + float(self.n) * self.h

    # ---------- rhythm generator, Eqs. 2 and 6 ----------
    def _phase_velocity(self, omega: float, phi: Sequence[float]) -> list[float]:
        K, Dl, C, Dc = self.K, self.Delta, self.C, self.Dc
        out = []
        for i in range(N):
            g1 = 0.0
            for j in range(N):
                if K[i][j] != 0.0:
                    g1 -= K[i][j] * math.sin(phi[i] - phi[j] - Dl[i][j])
                if C[i][j] != 0.0:
                    g1 -= C[i][j] * math.sin(phi[i] - phi[j] - Dc[i][j])
            out.append(omega + g1)
        return out

    def _integrate(self, h: float, n_sub: int) -> None:
        """Classical RK4 over h in n_sub equal substeps (g2 = 0 between landings)."""
        omega = self.omega()
        dt = h / float(n_sub)
        half = 0.5 * dt
        sixth = dt / 6.0
        phi = self.phi
        for _ in range(n_sub):
            k1 = self._phase_velocity(omega, phi)
            k2 = self._phase_velocity(omega, [phi[i] + half * k1[i] for i in range(N)])
            k3 = self._phase_velocity(omega, [phi[i] + half * k2[i] for i in range(N)])
            k4 = self._phase_velocity(omega, [phi[i] + dt * k3[i] for i in range(N)])
            phi = [phi[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(N)]
        self.phi = phi

    # ---------- pattern formation, Sec. II B 2 / Fig. 3 ----------
    def stride(self, t: float) -> float:
        """Stride ramp (Sec. III A): D (1 - cos(pi t / ramp_time)) / 2 until ramp_time."""
        p = self.p
        if p["ramp_time"] > 0.0 and t < p["ramp_time"]:
            return p["D"] * (0.5 * (1.0 - math.cos(PI * t / p["ramp_time"])))
        return p["D"]

    def tip_target(self, i: int, D_eff: float, phi_aep: float) -> tuple[float, float]:
        p = self.p
        phi = self.phi[i]
        z_line = -p["hip_height"]
        x0 = self.x_offset(i)
        x_pep = x0 - 0.5 * D_eff
        x_aep = x0 + 0.5 * D_eff
        mode = self.mode[i]
        if mode == SWING:  # upper arc of the closed curve
            u = phi / phi_aep
            u = min(max(u, 0.0), 1.0)
            x = x_pep + D_eff * (0.5 * (1.0 - math.cos(PI * u)))
            z = z_line + p["swing_height"] * math.sin(PI * u)
        elif mode == LATE:  # past the AEP without a touchdown: the late_foot option (model.c)
            if p["late_foot"] == LATE_CLOSED_CURVE:  # the closed curve's lower arc back to the PEP
                u = 1.0 + (phi - phi_aep) / (TWO_PI - phi_aep)
                if u > 2.0:
                    u = 2.0
                x = x_pep + D_eff * (0.5 * (1.0 - math.cos(PI * u)))
                z = z_line + p["swing_height"] * math.sin(PI * u)
            elif p["late_foot"] == LATE_HOLD:  # held at the AEP on the stance line
                x, z = x_aep, z_line
            else:  # straight down from the AEP, clamped at the reach
                r_max = p["reach_fraction"] * (p["l1"] + p["l2"])
                depth = p["descent_rate"] * (phi - phi_aep) / self.omega()
                z_min = -math.sqrt(r_max * r_max - x_aep * x_aep)
                if depth < 0.0:
                    depth = 0.0
                x = x_aep
                z = z_line - depth
                if z < z_min:
                    z = z_min
        else:  # stance: straight line LP -> PEP, linear in phase
            s = (phi - self.phi_start[i]) / (TWO_PI - self.phi_start[i])
            s = min(max(s, 0.0), 1.0)
            x = self.lp[i][0] + (x_pep - self.lp[i][0]) * s
            z = self.lp[i][1] + (z_line - self.lp[i][1]) * s
        return x, z

    @staticmethod
    def inverse_kinematics(x: float, z: float, l1: float, l2: float, knee_dir: int) -> tuple[float, float]:
        """x = -l1 sin t1 - l2 sin(t1+t2), z = -l1 cos t1 - l2 cos(t1+t2); knee forward <=> t2 > 0."""
        c = (x * x + z * z - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        c = min(max(c, -1.0), 1.0)
        q2 = float(knee_dir) * math.acos(c)
        q1 = math.atan2(-x, -z) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        return q1, q2

    @staticmethod
    def forward_kinematics(t1, t2, l1: float = 0.08, l2: float = 0.08):
        t1, t2 = np.asarray(t1), np.asarray(t2)
        return (-l1 * np.sin(t1) - l2 * np.sin(t1 + t2), -l1 * np.cos(t1) - l2 * np.cos(t1 + t2))

    # ---------- state ----------
    def _initialize(self) -> None:
        p = self.p
        phi_aep = self.phi_aep()
        self.n = 0
        self.phi = [p[f"phi0_{i}"] for i in range(1, 5)]
        self.mode = [STANCE if self.phi[i] >= phi_aep else SWING for i in range(N)]
        self.phi_start = [phi_aep] * N
        self.lp = [(self.x_offset(i) + 0.5 * self.stride(0.0), -p["hip_height"]) for i in range(N)]
        self.t_last_touch = [0.0] * N
        self.armed = [False] * N
        self.landings = np.zeros(N, dtype=int)
        self.phi_land = np.zeros(N)
        self.phase = np.zeros(N)
        self.theta_ref = np.zeros((N, 2))
        self.tip = np.zeros((N, 2))
        self._update_outputs()

    def _update_outputs(self) -> None:
        p = self.p
        phi_aep = self.phi_aep()
        D_eff = self.stride(self.elapsed())
        self.D_eff = D_eff
        for i in range(N):
            x, z = self.tip_target(i, D_eff, phi_aep)
            self.tip[i] = (x, z)
            self.theta_ref[i] = self.inverse_kinematics(x, z, p["l1"], p["l2"], self.knee[i])
            self.phase[i] = wrap_2pi(self.phi[i])

    @property
    def stance(self) -> np.ndarray:
        return np.array([m == STANCE for m in self.mode])

    def step(self, contacts: Sequence[bool], theta: Sequence[Sequence[float]] | None = None) -> None:
        """One communication step t_n -> t_n + h with contact_i(t_{n+1}) (Gauss-Seidel order) and, for
        landing_position = 1, the measured joint angles theta[i] = (hip, knee) of the same instant
        (default: the inputs' start values, the standing posture)."""
        p = self.p
        h = self.h
        n_sub = 1
        if p["internal_step"] > 0.0 and p["internal_step"] < h:
            n_sub = int(math.ceil(h / p["internal_step"] - 1e-9))
        # (1) integrate Eq. 2 (g2 = 0) over the step
        self._integrate(h, n_sub)
        self.n += 1
        t_now = self.elapsed()
        phi_aep = self.phi_aep()
        D_eff = self.stride(t_now)
        for i in range(N):
            contact = bool(contacts[i])
            # (2) phase crossings
            if self.mode[i] == STANCE and self.phi[i] >= TWO_PI:
                self.phi[i] = math.fmod(self.phi[i], TWO_PI)
                self.mode[i] = SWING
                self.armed[i] = False
                self.t_last_touch[i] = t_now
            if self.mode[i] == SWING and self.phi[i] >= phi_aep:
                self.mode[i] = LATE
            if self.mode[i] == STANCE:
                continue  # chatter in stance is ignored
            # (3) landing -> phase resetting (Eq. 7)
            if contact and self.armed[i]:
                if p["landing_position"] == LP_MEASURED:
                    t1, t2 = theta[i] if theta is not None else V.STANDING_ANGLES[i + 1]
                    self.lp[i] = (-p["l1"] * math.sin(t1) - p["l2"] * math.sin(t1 + t2),
                                  -p["l1"] * math.cos(t1) - p["l2"] * math.cos(t1 + t2))
                else:
                    self.lp[i] = self.tip_target(i, D_eff, phi_aep)
                self.phi_land[i] = wrap_2pi(self.phi[i])
                self.phi[i] = phi_aep
                self.phi_start[i] = phi_aep
                self.mode[i] = STANCE
                self.landings[i] += 1
            elif contact:
                self.t_last_touch[i] = t_now
            elif (not self.armed[i] and (t_now - self.t_last_touch[i]) + 0.5 * h >= p["debounce_time"]
                  and (self.mode[i] == LATE or self.phi[i] >= p["arm_fraction"] * phi_aep)):
                self.armed[i] = True
        # (4) joint targets from the new phases
        self._update_outputs()
