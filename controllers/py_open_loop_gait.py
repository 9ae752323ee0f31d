"""PyOpenLoopGait: an open-loop gait generator written in Python and packaged with pythonfmu.

It meets the quadruped-controller contract (docs/controller-contract.md) with the
same limb-tip curve as the CPGs (swing arc PEP -> AEP over [0, phi_AEP), straight
stance line AEP -> PEP over [phi_AEP, 2pi), Aoi et al. 2011 Sec. II B 2) but with
neither oscillator coupling (Eq. 6) nor phase resetting (Eq. 7): every phase runs
at omega = 2pi/(T_sw + T_st) from its initial value phi0_i. So its gait is the
initial state's, whatever the body does (the "neither (6) nor (7)" case of
Sec. II D). The contact inputs are accepted (the contract requires them) and only
counted per limb on rising edges (``touchdowns_i``); they never change the pattern.

This file is self-contained (math + pythonfmu only) because pythonfmu copies it
into the FMU's resources and imports it there. Build:

    cosim fmu build --name PyOpenLoopGait        # -> fmus/PyOpenLoopGait.fmu

pythonfmu 0.7 cannot declare units or the ModelStructure's InitialUnknowns; the
build (controllers/build.py:build_python_fmu) adds both to the modelDescription
from UNITS below, so the FMU passes `fmpy validate` and the contract's unit checks.
"""
from __future__ import annotations

import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

TWO_PI = 2.0 * math.pi
# walk-like start: Delta_12 = Delta_34 = pi, Delta_13 = pi/2 (as PhaseResetCPG's default)
PHI0 = (math.pi / 2 + 0.1, 3 * math.pi / 2 + 0.1, 0.1, math.pi + 0.1)

#: unit of every Real variable (read by the build, which writes them into modelDescription.xml)
UNITS: dict[str, str] = {
    "T_sw": "s", "T_st": "s", "ramp_time": "s", "D": "m", "swing_height": "m", "hip_height": "m",
    "x_offset": "m", "l1": "m", "l2": "m", "reach_fraction": "1",
    **{f"phi0_{i}": "rad" for i in range(1, 5)}, **{f"phase_{i}": "rad" for i in range(1, 5)},
    **{f"theta_ref_{i}_{j}": "rad" for i in range(1, 5) for j in (1, 2)},
}


class PyOpenLoopGait(Fmi2Slave):
    author = "quadruped-cosim"
    description = ("Open-loop gait generator (no coupling, no phase resetting) meeting the quadruped "
                   "controller contract; Aoi et al. PRE 83, 061909 (2011) limb-tip curves")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=5.0, step_size=1e-4)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.T_sw, self.T_st, self.D = 0.1, 0.3, 0.056
        self.ramp_time, self.swing_height, self.hip_height, self.x_offset = 3.0, 0.015, 0.14, 0.0
        self.l1, self.l2, self.reach_fraction = 0.08, 0.08, 0.99
        self.knee_dir_fore, self.knee_dir_hind = 1, -1
        for i in range(1, 5):
            setattr(self, f"phi0_{i}", PHI0[i - 1])
            setattr(self, f"contact_{i}", False)
            setattr(self, f"phase_{i}", PHI0[i - 1])
            setattr(self, f"stance_{i}", False)
            setattr(self, f"touchdowns_{i}", 0)
            for j in (1, 2):
                setattr(self, f"theta_ref_{i}_{j}", 0.0)
        self._phi = list(PHI0)
        self._prev_contact = [False] * 4
        self._t = 0.0
        self._error = ""

        tun, fix = Fmi2Variability.tunable, Fmi2Variability.fixed
        par, inp, out = Fmi2Causality.parameter, Fmi2Causality.input, Fmi2Causality.output
        R = lambda n, c, v, d: self.register_variable(Real(n, causality=c, variability=v, description=d))  # noqa
        R("T_sw", par, tun, "swing duration [s] (Eq. 3)")
        R("T_st", par, tun, "stance duration [s] (Eq. 3); sets omega and the duty factor beta")
        R("D", par, tun, "distance AEP-PEP [m] after the stride ramp")
        R("ramp_time", par, tun, "stride ramp [s]: D_eff = D (1 - cos(pi t/ramp_time))/2 from 0; 0 = none")
        R("swing_height", par, tun, "apex height of the swing curve above the stance line [m]")
        R("hip_height", par, tun, "depth of the stance line below the hip [m]")
        R("x_offset", par, tun, "forward shift of the stance-line centre from below the hip [m]")
        for i in range(1, 5):
            R(f"phi0_{i}", par, fix, f"initial phase of limb {i} [rad] in [0, 2pi); it is never corrected")
        R("l1", par, fix, "upper link length [m] for the inverse kinematics")
        R("l2", par, fix, "lower link length [m] for the inverse kinematics")
        R("reach_fraction", par, fix, "commanded tip distance from the hip <= reach_fraction*(l1+l2) [-]")
        for n in ("knee_dir_fore", "knee_dir_hind"):
            self.register_variable(Integer(n, causality=par, variability=fix,
                                           description="knee bending [-]: +1 forward (theta2 > 0), -1 backward"))
        for i in range(1, 5):
            self.register_variable(Boolean(f"contact_{i}", causality=inp, variability=Fmi2Variability.discrete,
                                           description=f"true while the tip of limb {i} touches the ground "
                                                       f"(counted only)"))
        for i in range(1, 5):
            R(f"phase_{i}", out, Fmi2Variability.continuous, f"phase phi_{i} [rad] in [0, 2pi); 0 = PEP")
        for i in range(1, 5):
            for j in (1, 2):
                R(f"theta_ref_{i}_{j}", out, Fmi2Variability.continuous,
                  f"target angle [rad] of joint {j} ({'hip' if j == 1 else 'knee'}) of limb {i}")
        for i in range(1, 5):
            self.register_variable(Boolean(f"stance_{i}", causality=out, variability=Fmi2Variability.discrete,
                                           description=f"true while limb {i} is on its stance line"))
        for i in range(1, 5):
            self.register_variable(Integer(f"touchdowns_{i}", causality=out,
                                           variability=Fmi2Variability.discrete,
                                           description=f"rising edges of contact_{i} since initialization [-]"))

    # ---- checks and initialization ----
    def _check(self) -> None:
        """Raise ValueError naming the first unusable parameter (pythonfmu logs it, the call fails)."""
        for name in ("T_sw", "T_st", "l1", "l2", "hip_height"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"PyOpenLoopGait: {name} = {v} must be > 0")
        for name in ("D", "ramp_time", "swing_height"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"PyOpenLoopGait: {name} = {v} must be >= 0")
        if not 0 < self.reach_fraction <= 1:
            raise ValueError(f"PyOpenLoopGait: reach_fraction = {self.reach_fraction} must be in (0, 1]")
        r_far = math.hypot(abs(self.x_offset) + 0.5 * self.D, self.hip_height)
        if r_far > self.reach_fraction * (self.l1 + self.l2):
            raise ValueError(f"PyOpenLoopGait: D = {self.D} m, hip_height = {self.hip_height} m: the stance line "
                             f"end is {r_far:.4f} m from the hip, beyond reach_fraction*(l1+l2)")
        for i in range(1, 5):
            v = getattr(self, f"phi0_{i}")
            if not 0 <= v < TWO_PI:
                raise ValueError(f"PyOpenLoopGait: phi0_{i} = {v} rad must be in [0, 2pi)")
        for name in ("knee_dir_fore", "knee_dir_hind"):
            if getattr(self, name) not in (1, -1):
                raise ValueError(f"PyOpenLoopGait: {name} = {getattr(self, name)} must be +1 or -1")

    def exit_initialization_mode(self):
        # pythonfmu 0.7 turns an exception into fmi2Fatal (after which the importer may not even
        # free the instance), and ignores this method's return value. So a bad parameter is
        # logged here as an error and the first doStep fails (returns False -> not fmi2OK).
        try:
            self._check()
            self._error = ""
        except ValueError as e:
            self._error = str(e)
            # pythonfmu forwards log messages only for the categories the importer enabled; cosim's
            # FmuUnit enables the error categories, so this message becomes the failed run's reason
            self.log(self._error, Fmi2Status.error)
            return
        self._phi = [getattr(self, f"phi0_{i}") for i in range(1, 5)]
        self._prev_contact = [bool(getattr(self, f"contact_{i}")) for i in range(1, 5)]
        self._t = 0.0
        self._outputs()

    # ---- pattern ----
    def _outputs(self) -> None:
        T_sw, T_st = self.T_sw, self.T_st
        phi_aep = TWO_PI * T_sw / (T_sw + T_st)  # 2pi(1 - beta), Eq. 3
        D = self.D
        if self.ramp_time > 0 and self._t < self.ramp_time:
            D = D * 0.5 * (1.0 - math.cos(math.pi * self._t / self.ramp_time))
        z_line = -self.hip_height
        x_pep, x_aep = self.x_offset - 0.5 * D, self.x_offset + 0.5 * D
        l1, l2 = self.l1, self.l2
        r_max = self.reach_fraction * (l1 + l2)
        for i in range(4):
            phi = self._phi[i]
            if phi < phi_aep:
                u = phi / phi_aep
                x = x_pep + D * 0.5 * (1.0 - math.cos(math.pi * u))
                z = z_line + self.swing_height * math.sin(math.pi * u)
                stance = False
            else:
                s = (phi - phi_aep) / (TWO_PI - phi_aep)
                x = x_aep + (x_pep - x_aep) * s
                z = z_line
                stance = True
            r = math.hypot(x, z)
            if r > r_max:
                x, z = x * r_max / r, z * r_max / r
            kdir = self.knee_dir_fore if i < 2 else self.knee_dir_hind
            c = (x * x + z * z - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
            q2 = kdir * math.acos(max(-1.0, min(1.0, c)))
            t1 = math.atan2(-x, -z) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
            n = i + 1
            setattr(self, f"theta_ref_{n}_1", t1)
            setattr(self, f"theta_ref_{n}_2", q2)
            setattr(self, f"phase_{n}", phi)
            setattr(self, f"stance_{n}", stance)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._error:
            self.log(f"doStep refused: {self._error}", Fmi2Status.error)
            return False
        omega = TWO_PI / (self.T_sw + self.T_st)  # Eq. 3; g1 = g2 = 0
        dphi = omega * step_size
        self._phi = [(p + dphi) % TWO_PI for p in self._phi]
        self._t = current_time + step_size
        for i in range(4):
            c = bool(getattr(self, f"contact_{i + 1}"))
            if c and not self._prev_contact[i]:
                setattr(self, f"touchdowns_{i + 1}", getattr(self, f"touchdowns_{i + 1}") + 1)
            self._prev_contact[i] = c
        self._outputs()
        return True
