"""PyResetCPG: a small phase-resetting CPG in Python (pythonfmu), written to the quadruped-controller contract.

The tutorial's Python controller (docs/writing-a-controller.md). Aoi, Yamashita & Tsuchiya, PRE 83,
061909 (2011), Sec. II B, with the smallest choices that meet docs/controller-contract.md:

- phases φ_i (Eq. 2) at ω = 2π/(T_sw + T_st) (Eq. 3), coupled left-right only (Eq. 6 with Eq. 9:
  K12 = K21 = K34 = K43 = K_lr, Δ*12 = Δ*34 = π);
- phase resetting (Eq. 7): a touchdown sets the phase to φ_AEP, early (still in swing) or late (the
  phase past φ_AEP, the foot still descending); it counts once the foot has been off the ground
  for 5 ms (contacts chatter at lift-off) and past mid-swing (a foot may graze the ground while it
  rises);
- pattern: in swing the tip follows a half-sine arc from PEP to AEP, a late foot goes on straight
  down, and the stance runs on a straight line from where the foot landed to the PEP,
  hip_height below the hip; AEP−PEP = D, grown from 0 over ramp_time (standing at t = 0); 2-link
  inverse kinematics with fore knees forward, hind knees backward.

Build, check and use it:

    cosim fmu build --pythonfmu examples/controllers/py_reset_cpg.py --out fmus
    cosim inspect fmus/PyResetCPG.fmu --contract quadruped-controller --behaviour

The file must stay self-contained (math and pythonfmu only): pythonfmu copies it into the FMU.
"""
from __future__ import annotations

import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment

TWO_PI = 2.0 * math.pi
KNEE_FORE, KNEE_HIND = 1, -1      # the body's knees: fore forward (theta2 > 0), hind backward
HIP_HEIGHT = 0.14                 # m, the body's stance depth (docs/body.md)
L1 = L2 = 0.08                    # m, the body's links (Table I)
DEBOUNCE_S = 0.005                # s off the ground before a touchdown can count (lift-off chatter)
MAX_DESCENT_M = 0.015             # m, how far a late foot goes below the stance line
SWING, LATE, STANCE = 0, 1, 2

#: unit of every Real variable: `cosim fmu build --pythonfmu` writes them into modelDescription.xml
UNITS = {"T_sw": "s", "T_st": "s", "D": "m", "ramp_time": "s", "K_lr": "1/s", "swing_height": "m",
         "hip_height": "m", **{f"phi0_{i}": "rad" for i in range(1, 5)},
         **{f"phase_{i}": "rad" for i in range(1, 5)},
         **{f"theta_ref_{i}_{j}": "rad" for i in range(1, 5) for j in (1, 2)}}


class PyResetCPG(Fmi2Slave):
    author = "quadruped-cosim tutorial"
    description = "Phase-resetting CPG (Aoi et al. 2011, Eqs. 2, 6, 7, 9) written to the quadruped-controller contract"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=5.0, step_size=1e-4)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.T_sw, self.T_st, self.D, self.ramp_time = 0.1, 0.3, 0.056, 3.0
        self.K_lr, self.swing_height, self.hip_height = 10.0, 0.015, HIP_HEIGHT
        phi0 = (math.pi / 2 + 0.1, 3 * math.pi / 2 + 0.1, 0.1, math.pi + 0.1)
        par, tun, fix = Fmi2Causality.parameter, Fmi2Variability.tunable, Fmi2Variability.fixed
        reg = self.register_variable
        for name, what in (("T_sw", "swing duration (Eq. 3)"), ("T_st", "stance duration (Eq. 3)"),
                           ("D", "AEP-PEP distance of the stance line"), ("ramp_time", "stride ramp from standing"),
                           ("K_lr", "left-right coupling K12 = K21 = K34 = K43 (Eqs. 6, 9)"),
                           ("swing_height", "apex of the swing arc above the stance line"),
                           ("hip_height", "depth of the stance line below the hip")):
            reg(Real(name, causality=par, variability=tun, description=what))
        for i in range(1, 5):
            setattr(self, f"phi0_{i}", phi0[i - 1])
            reg(Real(f"phi0_{i}", causality=par, variability=fix, description=f"initial phase of limb {i}"))
        for i in range(1, 5):
            setattr(self, f"contact_{i}", False)
            reg(Boolean(f"contact_{i}", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete,
                        description=f"true while the tip of limb {i} touches the ground"))
        for i in range(1, 5):
            setattr(self, f"phase_{i}", phi0[i - 1])
            reg(Real(f"phase_{i}", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                     description=f"phase of limb {i} in [0, 2pi); 0 = PEP"))
            setattr(self, f"landings_{i}", 0)
            reg(Integer(f"landings_{i}", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                        description=f"phase resets (Eq. 7) of limb {i}"))
            for j in (1, 2):
                setattr(self, f"theta_ref_{i}_{j}", 0.0)
                reg(Real(f"theta_ref_{i}_{j}", causality=Fmi2Causality.output,
                         variability=Fmi2Variability.continuous, description=f"target of joint {j} of limb {i}"))
        self._phi = list(phi0)
        self._mode, self._lp, self._off_since, self._n = [SWING] * 4, [None] * 4, [0.0] * 4, 0

    def exit_initialization_mode(self):
        phi_aep = self._phi_aep()
        self._phi = [getattr(self, f"phi0_{i}") % TWO_PI for i in range(1, 5)]
        # a limb that starts at or past phi_AEP stands (stance from the AEP); the others swing
        self._mode = [STANCE if p >= phi_aep else SWING for p in self._phi]
        self._lp = [None] * 4          # landing point (x, z) of the current stance; None: the AEP
        self._off_since = [0.0] * 4    # s, since when the contact has been false in this swing
        self._n = 0
        self._outputs(0.0)  # the standing posture at t = 0

    def _phi_aep(self) -> float:
        return TWO_PI * self.T_sw / (self.T_sw + self.T_st)  # 2 pi (1 - beta), Eq. 3

    def do_step(self, current_time: float, step_size: float) -> bool:
        omega = TWO_PI / (self.T_sw + self.T_st)
        phi_aep = self._phi_aep()
        p, k = self._phi, self.K_lr
        # Eqs. 2, 6, 9: left-right coupling with desired differences pi (explicit Euler over the step)
        dp = [omega - k * math.sin(p[0] - p[1] - math.pi), omega - k * math.sin(p[1] - p[0] + math.pi),
              omega - k * math.sin(p[2] - p[3] - math.pi), omega - k * math.sin(p[3] - p[2] + math.pi)]
        p = [x + d * step_size for x, d in zip(p, dp)]
        self._n += 1
        t = self._n * step_size
        D, line = self._stride(t), -self.hip_height
        for i in range(4):
            if self._mode[i] == STANCE and p[i] >= TWO_PI:   # the PEP: lift off
                p[i] -= TWO_PI
                self._mode[i], self._off_since[i] = SWING, t
            if self._mode[i] == SWING and p[i] >= phi_aep:    # no touchdown yet: descend further
                self._mode[i] = LATE
            contact = bool(getattr(self, f"contact_{i + 1}"))
            if self._mode[i] == STANCE:
                continue
            # a touchdown counts once the foot has been off the ground for DEBOUNCE_S (lift-off
            # chatter) and has passed mid-swing (a graze while rising is no touchdown)
            armed = t - self._off_since[i] >= DEBOUNCE_S and (p[i] >= 0.5 * phi_aep or self._mode[i] == LATE)
            if contact and armed:  # Eq. 7: reset to phi_AEP; the stance starts where the tip is
                self._lp[i] = self._tip(i, p[i], D, line, phi_aep, omega)
                p[i], self._mode[i] = phi_aep, STANCE
                setattr(self, f"landings_{i + 1}", getattr(self, f"landings_{i + 1}") + 1)
            elif contact:
                self._off_since[i] = t
        self._phi = p
        self._outputs(t)
        return True

    def _stride(self, t: float) -> float:
        """AEP-PEP distance: grows from 0 (standing) to D over ramp_time, with zero slope at both ends."""
        if self.ramp_time <= 0 or t >= self.ramp_time:
            return self.D
        return self.D * 0.5 * (1.0 - math.cos(math.pi * t / self.ramp_time))

    def _tip(self, i: int, phi: float, D: float, line: float, phi_aep: float, omega: float) -> tuple[float, float]:
        mode = self._mode[i]
        if mode == SWING:   # half-sine arc PEP -> AEP
            u = phi / phi_aep
            return -0.5 * D + D * 0.5 * (1.0 - math.cos(math.pi * u)), line + self.swing_height * math.sin(math.pi * u)
        if mode == LATE:    # straight down from the AEP at the swing's own final speed
            rate = math.pi * self.swing_height / self.T_sw
            return 0.5 * D, max(line - rate * (phi - phi_aep) / omega, line - MAX_DESCENT_M)
        x0, z0 = self._lp[i] if self._lp[i] is not None else (0.5 * D, line)
        s = (phi - phi_aep) / (TWO_PI - phi_aep)  # stance: from the landing point to the PEP
        return x0 + (-0.5 * D - x0) * s, z0 + (line - z0) * s

    def _outputs(self, t: float) -> None:
        phi_aep = self._phi_aep()
        omega = TWO_PI / (self.T_sw + self.T_st)
        D = self._stride(t)
        for i in range(4):
            x, z = self._tip(i, self._phi[i], D, -self.hip_height, phi_aep, omega)
            knee = KNEE_FORE if i < 2 else KNEE_HIND
            c = (x * x + z * z - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
            t2 = knee * math.acos(max(-1.0, min(1.0, c)))
            t1 = math.atan2(-x, -z) - math.atan2(L2 * math.sin(t2), L1 + L2 * math.cos(t2))
            setattr(self, f"theta_ref_{i + 1}_1", t1)
            setattr(self, f"theta_ref_{i + 1}_2", t2)
            setattr(self, f"phase_{i + 1}", self._phi[i] % TWO_PI)
