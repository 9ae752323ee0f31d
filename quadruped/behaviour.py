"""The behavioural stage of the controller contract: drive the FMU alone and check what the body needs.

A controller can have every variable of the contract right and still run the body into a wrong gait:
reversed knees, another stance depth, all targets 0 at t = 0. This stage drives the FMU without the
body, through the public unit API (cosim.fmu_unit), in two scripted runs at the master's step h:

1. **free running**: every contact false for ``FREE_S``; the phases must advance at
   ω = 2π/(T_sw + T_st) (Eq. 3) over the last second (the coupling of Eq. 6 vanishes once the
   network has locked; PASS within ``OMEGA_TOL``).
2. **a virtual ground**: contact_i is true while limb i's commanded tip (forward kinematics of its
   theta_ref with the body's link lengths) is at or below the body's stance depth, i.e. a flat
   ground where the body's standing feet are. Run for ramp + ``GROUND_S``.

PASS/FAIL rows with the measured number (quadruped.contract.Row), each against the body it is checked
for (``Posture``: the defaults of body_exudyn.params, or a study's body parameters):

- t = 0 posture: each tip under its hip (|x| <= ``POSTURE_X_TOL``), a limb in stance (phase >=
  φ_AEP) at the stance depth (|z + depth| <= ``POSTURE_Z_TOL``), one in swing at most ``SWING_MAX_M``
  above it; knees bent to the body's side (sign of θ2 = knee_dir);
- free-running phase rate ω;
- in the last second on the ground: every swing lifts the tip at least ``SWING_LIFT_M`` above the
  ground; every stance moves the tip backwards by at least ``STANCE_BACK_M``;
- continuity: no theta_ref changes by more than ``MAX_TARGET_STEP_RAD`` in one step;
- landing counters (if the FMU has them): a counter rises by 1, only on a step whose contact is true.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from .contract import FAIL, OK, Row

#: seconds of free running (all contacts false); the rate is measured over the last second
FREE_S = 2.0
#: |measured rate / ω − 1| accepted in free running
OMEGA_TOL = 0.02
#: seconds on the virtual ground after the stride ramp (the last second is judged)
GROUND_S = 2.0
#: the t = 0 tip: at most this far (m) before or behind the hip, and from the stance depth
POSTURE_X_TOL = 0.005
POSTURE_Z_TOL = 0.001
#: a limb in swing at t = 0 may be lifted, at most this much (m) above the ground
SWING_MAX_M = 0.03
#: a swing lifts the tip at least this much (m) above the ground; a stance moves it this far back
SWING_LIFT_M = 0.005
STANCE_BACK_M = 0.01
#: The largest change of a joint target in one 0.1 ms step (rad). The body's PD joints (Eq. 4,
#: κ = 10 N m/rad on links of about 2e-4 kg m² about their joint) have a natural frequency near
#: 220 rad/s, a rise time of several ms: a target that moves 0.02 rad in 0.1 ms (200 rad/s) is
#: a jump the joint cannot follow, and it kicks the body. The built-ins' largest step is below 0.003 rad
#: (a phase reset at touchdown moves the target along the stance line, not across it).
MAX_TARGET_STEP_RAD = 0.02
#: ground contact: the commanded tip within this much (m) of the ground counts as touching
GROUND_EPS = 1e-4


@dataclass(frozen=True)
class Posture:
    """What the body expects of the controller's targets (body_exudyn.params)."""
    l_upper: float       # m
    l_lower: float       # m
    stance_depth: float  # m, tip below the hip when standing
    knee_dir_fore: int   # +1 knee forward (θ2 > 0), -1 backward
    knee_dir_hind: int

    @classmethod
    def of_body(cls, parameters: Mapping[str, float] | None = None) -> "Posture":
        from body_exudyn.params import BodyParams
        d = BodyParams()
        p = dict(parameters or {})
        get = lambda k: float(p.get(k, getattr(d, k)))  # noqa: E731
        return cls(get("l_upper"), get("l_lower"), get("stance_depth0"), int(get("knee_dir_fore")),
                   int(get("knee_dir_hind")))

    def describe(self) -> str:
        side = {1: "forward", -1: "backward"}
        return (f"stance depth {self.stance_depth:g} m, fore knees {side.get(self.knee_dir_fore, '?')}, hind knees "
                f"{side.get(self.knee_dir_hind, '?')}, links {self.l_upper:g}/{self.l_lower:g} m")


def tips(theta: np.ndarray, p: Posture) -> tuple[np.ndarray, np.ndarray]:
    """Tip x, z relative to the hip for theta (..., 4, 2) (docs/controller-contract.md, Frames)."""
    t1, t2 = theta[..., 0], theta[..., 1]
    x = -p.l_upper * np.sin(t1) - p.l_lower * np.sin(t1 + t2)
    z = -p.l_upper * np.cos(t1) - p.l_lower * np.cos(t1 + t2)
    return x, z


_THETA = [f"theta_ref_{i}_{j}" for i in range(1, 5) for j in (1, 2)]
_PHASE = [f"phase_{i}" for i in range(1, 5)]
_CONTACT = [f"contact_{i}" for i in range(1, 5)]
_COUNT = [f"landings_{i}" for i in range(1, 5)]


class _NonFinite(Exception):
    """An output is NaN or infinite (the body would fail at once)."""


class _Driver:
    """One FMU instance through cosim's FmuUnit, stepped with given contacts."""

    def __init__(self, fmu: Path, parameters: Mapping[str, float], h: float, name: str):
        from cosim.fmu_unit import FmuUnit
        self.u = FmuUnit(fmu, name=name)
        if parameters:
            self.u.set_parameters(dict(parameters))
        self.u.initialize(h)
        self.get_theta, self.theta = self.u.make_getter(_THETA)
        self.get_phase, self.phase = self.u.make_getter(_PHASE)
        self.counters = all(c in self.u.variables for c in _COUNT)
        if self.counters:
            self.get_count, self.count = self.u.make_getter(_COUNT)
        self.set_contact, self.contact = self.u.make_setter(_CONTACT)
        self.read()

    def read(self) -> None:
        self.get_theta()
        self.get_phase()
        if self.counters:
            self.get_count()
        if not (np.isfinite(self.theta).all() and np.isfinite(self.phase).all()):
            bad = [n for n, v in zip(_THETA + _PHASE, np.r_[self.theta, self.phase]) if not np.isfinite(v)]
            raise _NonFinite(f"{bad[0]} = {np.r_[self.theta, self.phase][(_THETA + _PHASE).index(bad[0])]} at "
                             f"t = {self.u.n * self.u.step_size:.4f} s")

    def step(self, contact: np.ndarray) -> None:
        self.contact[:] = contact
        self.set_contact()
        self.u.step()
        self.read()

    def close(self) -> None:
        self.u.terminate()


def _param(fmu_vars, parameters: Mapping[str, float], name: str) -> float:
    if name in parameters:
        return float(parameters[name])
    v = fmu_vars.get(name)
    return float(v.start) if v is not None and v.start is not None else math.nan


def check_behaviour(fmu: str | Path, parameters: Mapping[str, float] | None = None, posture: Posture | None = None,
                    h: float = 1e-4) -> list[Row]:
    """The behavioural rows of an FMU (see the module docstring). Never raises for a bad FMU: a
    failure to load, initialise or step is a FAIL row."""
    from cosim.fmu_unit import FmuLoadError, FmuProcessConflict
    from cosim.unit import StepFailed, UnitError
    parameters = dict(parameters or {})
    posture = posture or Posture.of_body()
    rows: list[Row] = []
    try:
        free = _Driver(Path(fmu), parameters, h, "behaviour_free")
    except FmuProcessConflict:
        raise  # not the FMU's fault: another process must check it (behaviour_task)
    except (FmuLoadError, UnitError, StepFailed, OSError) as e:
        return [Row("behaviour", "the FMU instantiates and initialises", str(e)[:200], FAIL)]
    except _NonFinite as e:
        return [Row("outputs are finite", "finite theta_ref and phases", str(e), FAIL)]
    variables = free.u.variables
    T_sw, T_st = _param(variables, parameters, "T_sw"), _param(variables, parameters, "T_st")
    omega = 2 * math.pi / (T_sw + T_st)
    ramp = _param(variables, parameters, "ramp_time")
    ramp = 0.0 if math.isnan(ramp) else ramp

    # ---- t = 0 posture
    theta0 = free.theta.reshape(4, 2).copy()
    x0, z0 = tips(theta0, posture)
    depth = posture.stance_depth
    dx = float(np.max(np.abs(x0)))
    rows.append(Row("t=0: tips under the hips", f"|x| <= {POSTURE_X_TOL * 1000:g} mm",
                    f"largest |x| {dx * 1000:.2f} mm (" + ", ".join(f"{v * 1000:+.1f}" for v in x0) + " mm)",
                    OK if dx <= POSTURE_X_TOL else FAIL))
    # a limb in stance at t = 0 (phase >= φ_AEP) stands at the depth; one in swing may be lifted
    phi_aep = 2 * math.pi * T_sw / (T_sw + T_st)
    stance0 = free.phase >= phi_aep
    above = z0 + depth  # m above the ground
    ok_z = all((abs(a) <= POSTURE_Z_TOL) if st else (-POSTURE_Z_TOL <= a <= SWING_MAX_M)
               for a, st in zip(above, stance0))
    rows.append(Row("t=0: stance depth", f"stance tips {depth:g} m below the hips (± {POSTURE_Z_TOL * 1000:g} mm), "
                    f"swing tips up to {SWING_MAX_M * 1000:g} mm above",
                    "tip depths " + ", ".join(f"{-v:.4f}{'' if st else ' (swing)'}" for v, st in zip(z0, stance0))
                    + " m", OK if ok_z else FAIL))
    want = [posture.knee_dir_fore] * 2 + [posture.knee_dir_hind] * 2
    signs = [int(np.sign(t)) if abs(t) > 0.01 else 0 for t in theta0[:, 1]]
    side = {1: "fwd", -1: "back", 0: "straight"}
    rows.append(Row("t=0: knee directions", "θ2 sign " + " ".join(side[w] for w in want) + " (limbs 1-4)",
                    "θ2 = " + ", ".join(f"{t:+.3f}" for t in theta0[:, 1]) + " rad: "
                    + " ".join(side[s] for s in signs), OK if signs == want else FAIL))

    # ---- free running
    try:
        n_free = int(round(FREE_S / h))
        n_half = n_free // 2
        off = np.zeros(4, dtype=bool)
        unwrap = np.zeros(4)
        last = free.phase.copy()
        at_half = None
        for n in range(n_free):
            free.step(off)
            d = (free.phase - last) % (2 * math.pi)
            unwrap += d
            last = free.phase.copy()
            if n + 1 == n_half:
                at_half = unwrap.copy()
        rate = (unwrap - at_half) / ((n_free - n_half) * h)
        err = float(np.max(np.abs(rate / omega - 1)))
        rows.append(Row("free running: phase rate", f"ω = 2π/(T_sw+T_st) = {omega:.3f} rad/s (± {OMEGA_TOL:.0%})",
                        "dφ/dt = " + ", ".join(f"{r:.3f}" for r in rate) + f" rad/s (worst {err:+.1%})",
                        OK if err <= OMEGA_TOL else FAIL))
    except (StepFailed, UnitError) as e:
        rows.append(Row("free running", "steps without error", str(e)[:200], FAIL))
    except _NonFinite as e:
        rows.append(Row("outputs are finite", "finite theta_ref and phases (free running)", str(e), FAIL))
    finally:
        free.close()

    # ---- on a virtual ground
    try:
        g = _Driver(Path(fmu), parameters, h, "behaviour_ground")
    except (FmuLoadError, UnitError, StepFailed, OSError) as e:
        rows.append(Row("virtual ground", "the FMU instantiates again", str(e)[:200], FAIL))
        return rows
    except _NonFinite as e:
        rows.append(Row("outputs are finite", "finite theta_ref and phases", str(e), FAIL))
        return rows
    try:
        n_total = int(round((ramp + GROUND_S) / h))
        n_judge = n_total - int(round(1.0 / h))
        xs, zs = np.empty((n_total + 1, 4)), np.empty((n_total + 1, 4))
        cs = np.zeros((n_total + 1, 4), dtype=bool)
        th = np.empty((n_total + 1, 8))
        cnt = np.zeros((n_total + 1, 4), dtype=np.int64)
        th[0] = g.theta
        x, z = tips(g.theta.reshape(4, 2), posture)
        xs[0], zs[0] = x, z
        cs[0] = z <= -depth + GROUND_EPS
        if g.counters:
            cnt[0] = g.count
        for n in range(n_total):
            g.step(cs[n])
            th[n + 1] = g.theta
            x, z = tips(g.theta.reshape(4, 2), posture)
            xs[n + 1], zs[n + 1] = x, z
            cs[n + 1] = z <= -depth + GROUND_EPS  # the contact the next step sees
            if g.counters:
                cnt[n + 1] = g.count
    except (StepFailed, UnitError) as e:
        rows.append(Row("virtual ground", "steps without error", str(e)[:200], FAIL))
        return rows
    except _NonFinite as e:
        rows.append(Row("outputs are finite", "finite theta_ref and phases (on the ground)", str(e), FAIL))
        return rows
    finally:
        g.close()

    lifts, backs = [], []
    for i in range(4):
        c = cs[n_judge:, i]
        edges = np.flatnonzero(np.diff(c.astype(np.int8))) + 1  # indices where contact changes
        bounds = np.r_[0, edges, len(c)]
        for a, b in zip(bounds[:-1], bounds[1:]):
            if a == 0 or b == len(c):  # judge only whole phases
                continue
            seg = slice(n_judge + a, n_judge + b)
            if c[a]:
                backs.append(float(xs[n_judge + a, i] - xs[n_judge + b - 1, i]))
            else:
                lifts.append(float(np.max(zs[seg, i]) + depth))
    if lifts:
        lo = min(lifts)
        rows.append(Row("ground: swing lifts the tip", f">= {SWING_LIFT_M * 1000:g} mm above the ground, every swing",
                        f"{len(lifts)} swings, lowest apex {lo * 1000:.1f} mm", OK if lo >= SWING_LIFT_M else FAIL))
    else:
        rows.append(Row("ground: swing lifts the tip", "swings in the last second", "no complete swing: the tips "
                        "never left the ground (or never reached it)", FAIL))
    if backs:
        lo = min(backs)
        rows.append(Row("ground: stance moves the tip back", f">= {STANCE_BACK_M * 1000:g} mm backwards, every stance",
                        f"{len(backs)} stances, shortest {lo * 1000:.1f} mm", OK if lo >= STANCE_BACK_M else FAIL))
    else:
        rows.append(Row("ground: stance moves the tip back", "stances in the last second", "no complete stance", FAIL))
    jump = np.abs(np.diff(th, axis=0))
    k = np.unravel_index(int(np.argmax(jump)), jump.shape)
    worst = float(jump[k])
    rows.append(Row("continuity of theta_ref", f"<= {MAX_TARGET_STEP_RAD:g} rad per step (the PD joints' reach)",
                    f"largest step {worst:.4f} rad ({_THETA[k[1]]} at t = {(k[0] + 1) * h:.4f} s)",
                    OK if worst <= MAX_TARGET_STEP_RAD else FAIL))
    if g.counters:
        # step n (t_n -> t_n+1) gets contact cs[n]; its counters are cnt[n + 1]. A landing is counted
        # while the foot is on the ground, one at a time: a counter may rise on any step whose contact
        # input is true (on the rising edge, or later if the controller confirms a touchdown its own
        # way), by 1. The recorder reads the counters after every step, so it needs nothing more.
        step_rise = np.diff(cnt, axis=0)
        rose = step_rise > 0
        bad = int(np.sum(rose & ~cs[:-1])) + int(np.sum(step_rise > 1)) + int(np.sum(step_rise < 0))
        rows.append(Row("landing counters", "rise by 1, only on a step whose contact is true",
                        f"{int(rose.sum())} landings, {bad} off the ground, by more than 1 or backwards",
                        OK if bad == 0 else FAIL))
    return rows


def behaviour_task(fmu: str, parameters: dict, posture: Posture | None, h: float, emit=None) -> list[tuple]:
    """check_behaviour as a child-process task (cosim.child): a crashing FMU takes only the child; a
    pythonfmu FMU whose script module this process already holds is checked in a fresh one."""
    from cosim.child import NeedsFreshProcess
    from cosim.fmu_unit import FmuProcessConflict
    try:
        return [tuple(r) for r in check_behaviour(fmu, parameters, posture, h)]
    except FmuProcessConflict:
        raise NeedsFreshProcess() from None
