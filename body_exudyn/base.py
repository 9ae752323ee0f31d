"""The body's contract as a co-simulation unit (cosim.unit.Unit), shared by both bodies.

:class:`BodyUnitBase` holds everything but the integrator: the variables (parameters, inputs,
outputs and their documentation), parameter checks (including the stability bound of the held
contact, :mod:`body_exudyn.stability`), the derived values of Eq. (8), the packed buffers of
:mod:`body_exudyn.boundary` (S: gains, targets, anchors; Y: outputs; C: contact flags), getters,
setters and the end of each step. A body supplies :meth:`_build` and :meth:`_advance`:
``body_exudyn.BodyUnit`` with Exudyn's ObjectKinematicTree and RK44, ``body_numba.BodyUnit``
with the compiled twin of the same tree."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np

from cosim import native
from cosim.unit import (Causality, StepFailed, Unit, UnitError, Variability, Variable,
                        VarType)

from . import boundary
from . import kernels as K
from . import stability
from .params import CONTACT_MODES, JOINTS, LIMBS, BodyParams, check_value
from .tree import IDX_WAIST, LIMB_JOINT, NQ, TreeData

R, B = VarType.REAL, VarType.BOOLEAN
PAR, CALC, IN, OUT = (Causality.PARAMETER, Causality.CALCULATED_PARAMETER, Causality.INPUT,
                      Causality.OUTPUT)
FIX, TUN, CONT, DISC = Variability.FIXED, Variability.TUNABLE, Variability.CONTINUOUS, Variability.DISCRETE

_PARAM_DOC = {
    "m_body": ("kg", "mass of each of the front and rear bodies (Table I)"),
    "body_length": ("m", "length of each body along x (Table I)"),
    "body_width": ("m", "width of each body along y (Table I); hips at +-width/2"),
    "body_height": ("m", "height of each body (box inertia only; our choice)"),
    "m_upper": ("kg", "upper limb link mass (Table I)"),
    "m_lower": ("kg", "lower limb link mass (Table I)"),
    "l_upper": ("m", "upper limb link length (Table I)"),
    "l_lower": ("m", "lower limb link length (Table I)"),
    "link_radius": ("m", "link radius (solid-cylinder inertia)"),
    "hip_z": ("m", "hip height above the body COM plane"),
    "hip_x_mode": ("1", "hips fore-aft: 0 at the bodies' outer ends (corners), 1 beside each half's COM"),
    "waist_z": ("m", "waist roll axis height above the body COM plane"),
    "gravity": ("m/s2", "gravitational acceleration along -z"),
    "hip_height0": ("m", "initial hip height above ground"),
    "stance_depth0": ("m", "initial tip depth below the hip (IK standing posture)"),
    "knee_dir_fore": ("1", "initial posture: +1 fore knees forward (theta2 > 0), -1 backward"),
    "knee_dir_hind": ("1", "initial posture: +1 hind knees forward, -1 backward (CPG default)"),
    "kappa0_mode": ("1", "roll mode whose natural frequency is f (Eq. 8): 0 free-free with legs locked, "
                         "1 the two halves rocking on their feet (ground-line inertia), 2 the halves with their "
                         "legs turning about the waist axis, 3 the waist mode of the body standing on a diagonal "
                         "pair of feet (a trot's support; body_exudyn.waist_mode)"),
    "kappa0_set": ("kg.m2", "kappa0 of Eq. (8) given directly (e.g. held constant across body sizes); "
                            "NaN: computed by kappa0_mode"),
    "f": ("Hz", "waist natural frequency f, Eq. (8)"),
    "zeta0": ("1", "waist damping ratio zeta0, Eq. (8)"),
    "kappa_leg": ("N.m/rad", "shared limb P gain kappa, Eq. (4)"),
    "sigma_leg": ("N.m.s/rad", "shared limb D gain sigma, Eq. (4)"),
    "kappa_hip": ("N.m/rad", "P gain of the hips (joint 1), Eq. (4); NaN: kappa_leg"),
    "kappa_knee": ("N.m/rad", "P gain of the knees (joint 2), Eq. (4); NaN: kappa_leg"),
    "sigma_hip": ("N.m.s/rad", "D gain of the hips, Eq. (4); NaN: sigma_leg"),
    "sigma_knee": ("N.m.s/rad", "D gain of the knees, Eq. (4); NaN: sigma_leg"),
    "kappa0_scale": ("1", "kappa0 of Eq. (8) = kappa0_scale x (kappa0_set, or the kappa0_mode value)"),
    "K_TL_x": ("N/m", "tip-ground stiffness, x, Eq. (A8)"),
    "K_TL_y": ("N/m", "tip-ground stiffness, y, Eq. (A8)"),
    "K_TL_z": ("N/m", "tip-ground stiffness, z, Eq. (A8)"),
    "D_TL_x": ("N.s/m", "tip-ground damping, x, Eq. (A8)"),
    "D_TL_y": ("N.s/m", "tip-ground damping, y, Eq. (A8)"),
    "D_TL_z": ("N.s/m", "tip-ground damping, z, Eq. (A8)"),
    "contact_on": ("1", "1: ground contact model active; 0: no ground"),
    "contact_mode": ("1", "when Eq. (A8) is evaluated: 0 'stage', at every RK stage (the reference); 1 'step', "
                          "once per step at the step's start state and held over the step (zero-order hold; "
                          "refused outside its stability bound, docs/body.md)"),
    "fall_height": ("m", "step fails ('fall') if a hip, the front-body COM or the waist is lower"),
}


def _build_variables(p: BodyParams) -> dict[str, Variable]:
    vs: list[tuple] = []   # (name, type, causality, variability, unit, start, description)
    for name in BodyParams.FIXED + BodyParams.TUNABLE:
        u, d = _PARAM_DOC[name]
        vs.append((name, R, PAR, FIX if name in BodyParams.FIXED else TUN, u, getattr(p, name), d))
    vs.append(("theta_w0", R, PAR, FIX, "rad", 0.0, "initial waist angle"))
    for i in LIMBS:
        for j in JOINTS:
            vs.append((f"kappa_{i}_{j}", R, PAR, TUN, "N.m/rad", math.nan,
                       f"P gain of joint {j} of limb {i}, Eq. (4); NaN: use kappa_leg"))
            vs.append((f"sigma_{i}_{j}", R, PAR, TUN, "N.m.s/rad", math.nan,
                       f"D gain of joint {j} of limb {i}, Eq. (4); NaN: use sigma_leg"))
            vs.append((f"theta0_{i}_{j}", R, PAR, FIX, "rad", math.nan,
                       f"initial angle of joint {j} of limb {i}; NaN: IK standing posture"))
    vs.append(("kappa0", R, CALC, FIX, "kg.m2",
               None, "kappa0 of Eq. (8) in use (kappa0_set, or kappa0_free / kappa0_ground by kappa0_mode)"))
    vs.append(("kappa0_free", R, CALC, FIX, "kg.m2", None,
               "effective inertia of the free-free waist roll mode, legs locked (kappa0_mode = 0)"))
    vs.append(("kappa0_ground", R, CALC, FIX, "kg.m2", None,
               "reduced roll inertia I_f I_r/(I_f + I_r) of the halves about the ground line under the body "
               "axis (kappa0_mode = 1)"))
    vs.append(("kappa_w", R, CALC, TUN, "N.m/rad", None, "waist stiffness kappa0 (2 pi f)^2, Eq. (8)"))
    vs.append(("sigma_w", R, CALC, TUN, "N.m.s/rad", None, "waist damping 2 kappa0 zeta0 (2 pi f), Eq. (8)"))
    vs.append(("total_mass", R, CALC, FIX, "kg", None, "total mass of the model"))
    for i in LIMBS:
        for j in JOINTS:
            vs.append((f"theta_ref_{i}_{j}", R, IN, CONT, "rad", p.standing_angles(i)[j - 1],
                       f"target angle theta*_{i}{j} of joint {j} of limb {i}, Eq. (4)"))
    # outputs, in the order of the kernel's Y layout
    out = [("x_1", "m", "front-body COM x (world)"), ("x_2", "m", "front-body COM y (world)"),
           ("x_3", "m", "front-body COM z (world)"),
           ("euler_3", "rad", "front-body yaw psi (first of the 3-1-2 Euler angles)"),
           ("euler_1", "rad", "front-body roll phi (second, about the yawed x axis)"),
           ("euler_2", "rad", "front-body pitch theta (third, about the body y axis)"),
           ("theta_w", "rad", "waist roll angle (rear body relative to front, about body +x)")]
    out += [(f"theta_{i}_{j}", "rad", f"angle of joint {j} of limb {i}") for i in LIMBS for j in JOINTS]
    out += [("dx_1", "m/s", "front-body COM velocity x"), ("dx_2", "m/s", "front-body COM velocity y"),
            ("dx_3", "m/s", "front-body COM velocity z"), ("deuler_3", "rad/s", "yaw rate"),
            ("deuler_1", "rad/s", "roll-angle rate"), ("deuler_2", "rad/s", "pitch-angle rate"),
            ("dtheta_w", "rad/s", "waist angular velocity")]
    out += [(f"dtheta_{i}_{j}", "rad/s", f"angular velocity of joint {j} of limb {i}")
            for i in LIMBS for j in JOINTS]
    out += [(f"contact_flag_{i}", "1", "") for i in LIMBS]  # placeholder for Y[Y_CONTACT:+4] (float copy)
    out += [(f"tip_{i}_{c}", "m", f"tip of limb {i}, world {c}") for i in LIMBS for c in "xyz"]
    out += [(f"grf_{i}_{c}", "N", f"ground reaction force on tip {i}, world {c}, Eq. (A8)")
            for i in LIMBS for c in "xyz"]
    out += [(f"hip_{i}_z", "m", f"world height of hip (joint 1) of limb {i}") for i in LIMBS]
    out += [(f"slip_{i}", "m", f"horizontal distance of tip {i} from its anchor while in contact")
            for i in LIMBS]
    out += [("v_x", "m/s", "forward speed of the front body (= dx_1)"),
            ("waist_z_world", "m", "world height of the waist joint")]
    assert len(out) == K.Y_LEN
    names = [o[0] for o in out]  # the names of the kernel's output slots (kernels.Y_*)
    for first, offset in (("x_1", K.Y_Q), ("dx_1", K.Y_QT), ("contact_flag_1", K.Y_CONTACT), ("tip_1_x", K.Y_TIP),
                          ("grf_1_x", K.Y_GRF), ("hip_1_z", K.Y_HIP_Z), ("slip_1", K.Y_SLIP), ("v_x", K.Y_VX),
                          ("waist_z_world", K.Y_WAIST_Z)):
        assert names.index(first) == offset, (first, offset)
    variables: dict[str, Variable] = {}
    vr = 0
    for (name, t, c, v, u, s, d) in vs:
        variables[name] = Variable(name, vr, t, c, v, u, s, d)
        vr += 1
    for k, (name, u, d) in enumerate(out):
        if name.startswith("contact_flag_"):
            continue
        variables[name] = Variable(name, vr, R, OUT, CONT, u, None, d)
        vr += 1
    for i in LIMBS:
        variables[f"contact_{i}"] = Variable(f"contact_{i}", vr, B, OUT, DISC, "", False,
                                             f"tip {i} at or below the ground at the end of the step")
        vr += 1
    return variables, [o[0] for o in out]


_TREES: dict[tuple, TreeData] = {}
_WAIST: dict[tuple, dict] = {}


def _geometry_key(p: BodyParams) -> tuple:
    return tuple(getattr(p, f) for f in BodyParams.FIXED)


def _tree(p: BodyParams) -> TreeData:
    """The tree's geometry, built once per process for each set of fixed parameters (read-only)."""
    key = _geometry_key(p)
    if key not in _TREES:
        _TREES[key] = TreeData(p)
    return _TREES[key]


def _waist_inertias(p: BodyParams, td: TreeData, q_standing: np.ndarray) -> dict:
    """kappa0 and the halves' roll inertias (Eq. 8) for this geometry and standing posture, computed
    once per process (a study's runs share them)."""
    key = (_geometry_key(p), tuple(q_standing))
    if key not in _WAIST:
        _WAIST[key] = td.waist_inertias(q_standing)
    return dict(_WAIST[key])


def _kappa0_of_mode(p: BodyParams, td: TreeData, q_standing: np.ndarray, S: np.ndarray, wi: dict) -> float:
    """κ0 of Eq. 8 (kg m²) by kappa0_mode (0 free-free, 1 on the feet, 2 about the waist axis, 3 on a
    diagonal pair of feet); mode 3 linearises the standing body (body_exudyn.waist_mode), once per
    process for each geometry, gains and contact stiffness."""
    mode = int(p.kappa0_mode)
    if mode == 0:
        return wi["kappa0"]
    if mode == 1:
        return wi["kappa0_ground"]
    if mode == 2:
        return float(wi["I_red"])
    key = ("diagonal", _geometry_key(p), tuple(q_standing), tuple(S[K.S_KP:K.S_KP + 15]),
           (p.K_TL_x, p.K_TL_y, p.K_TL_z))
    if key not in _WAIST:
        from .waist_mode import AnchoredWaist
        aw = AnchoredWaist(td, q_standing, S, (p.K_TL_x, p.K_TL_y, p.K_TL_z))
        _WAIST[key] = {"inertia": aw.inertia(), "gravity_hz": aw.gravity_frequency()}
    wi["kappa0_diagonal"], wi["diagonal_gravity_hz"] = _WAIST[key]["inertia"], _WAIST[key]["gravity_hz"]
    return wi["kappa0_diagonal"]


class BodyUnitBase(Unit):
    """15-DOF two-body quadruped (Aoi et al. 2011), RK4, one step per call: the contract.

    ``Body(name="body", **parameter_values)``; parameters may also be set with
    ``set_parameters`` before ``initialize`` (tunable ones also between steps). Subclasses
    implement :meth:`_build` (the integrator, from the initial state) and :meth:`_advance`
    (one step, the new q, q̇ into the packed buffer), and may override :meth:`_gains_changed`."""

    def __init__(self, name: str = "body", **params: float):
        super().__init__(name)
        self._ready = False             # initialized: the integrator exists
        self.p = BodyParams()
        self._vars, self._out_names = _build_variables(self.p)
        self._theta_w0 = 0.0
        # value arrays: every Real variable has a slot in V (Y is a view on the output part)
        self._vindex: dict[str, int] = {}
        reals = [v for v in self._vars.values() if v.type is R and v.causality is not OUT]
        n_other = len(reals)
        for k, v in enumerate(reals):
            self._vindex[v.name] = k
        for k, nm in enumerate(self._out_names):
            if not nm.startswith("contact_flag_"):
                self._vindex[nm] = n_other + k
        self.V = np.zeros(n_other + K.Y_LEN)
        self.V[:n_other] = np.nan
        self.Y = self.V[n_other:]
        self.C = np.zeros(4, dtype=np.int32)
        self._cindex = {f"contact_{i}": i - 1 for i in LIMBS}
        # the packed buffers the kernels read (body_exudyn.boundary); the targets theta*_ij (inputs)
        # live only in S, from which each step takes them (Exudyn: to the tree's offset vector)
        self.B = np.zeros(boundary.B_LEN)
        self.Iarr = np.zeros(boundary.I_LEN, dtype=np.int64)
        self.S = boundary.views(self.B)["S"]
        self._sindex = {f"theta_ref_{i}_{j}": K.S_QREF + k for (i, j), k in LIMB_JOINT.items()}
        self.td = _tree(self.p)
        for v in self._vars.values():
            if v.causality is IN:
                self.S[self._sindex[v.name]] = v.start
            elif v.causality is PAR and v.start is not None:
                self.V[self._vindex[v.name]] = v.start
        self._refresh_derived()
        if params:
            self.set_parameters(params)

    # ---- description ---------------------------------------------------
    @property
    def variables(self) -> Mapping[str, Variable]:
        return self._vars

    def identity(self) -> dict:
        """Parameters (defaults included) plus the model's version: the source of the packages
        that compute its numbers (:meth:`_source_dirs`) and the version of numba."""
        from cosim.identity import package_version, source_hash
        return {**super().identity(), "version": package_version("quadruped-cosim"),
                "source": source_hash(tuple(str(d) for d in self._source_dirs())),
                "numba": package_version("numba")}

    def _source_dirs(self) -> list[Path]:
        return [Path(__file__).resolve().parent]

    # ---- parameters ----------------------------------------------------
    def _set_parameters_impl(self, values: dict[str, float]) -> None:
        if isinstance(values.get("contact_mode"), str):   # the mode by name: "stage" / "step"
            name = values["contact_mode"]
            if name not in CONTACT_MODES:
                raise UnitError(self.name, "set_parameters", f"parameter 'contact_mode' must be one of "
                                f"{sorted(CONTACT_MODES)} (or {sorted(CONTACT_MODES.values())}), got {name!r}")
            values = {**values, "contact_mode": float(CONTACT_MODES[name])}
        for name, val in values.items():
            msg = check_value(name, val)
            if msg:
                raise UnitError(self.name, "set_parameters", msg)
        # apply: shared gains first, so per-joint overrides in the same call win
        order = sorted(values, key=lambda n: 0 if n in ("kappa_leg", "sigma_leg") else 1)
        shared = ("kappa_leg", "sigma_leg", "kappa_hip", "kappa_knee", "sigma_hip", "sigma_knee")
        trial = BodyParams(**{f: getattr(self.p, f) for f in BodyParams.__dataclass_fields__
                              if f != "joint"}, joint=dict(self.p.joint))
        theta_w0 = self._theta_w0
        for name in order:
            v = float(values[name])
            if name == "theta_w0":
                theta_w0 = v
            elif name.startswith(("kappa_", "sigma_", "theta0_")) and name not in shared + ("kappa0_set", "kappa0_mode",
                                                                                          "kappa0_scale"):
                trial.joint[name] = v
            else:
                setattr(trial, name, v)
        d = trial.stance_depth0
        if d > trial.l_upper + trial.l_lower or d < abs(trial.l_upper - trial.l_lower):
            raise UnitError(self.name, "set_parameters",
                            f"parameter 'stance_depth0' = {d} is not reachable by the limb")
        if self._ready and any(n in stability.HOLD_PARAMETERS for n in values):
            self._check_stability(trial, "set_parameters")
        self.p = trial
        self._theta_w0 = theta_w0
        for name in values:
            self.V[self._vindex[name]] = float(values[name])
        if not self._ready:
            self.td = _tree(self.p)
            # until initialize, the targets' start values follow the initial posture, so that
            # the unit starts in (PD) equilibrium; targets set by a setter afterwards win
            if any(n in ("stance_depth0", "knee_dir_fore", "knee_dir_hind", "l_upper", "l_lower")
                   or n.startswith("theta0_") for n in values):
                for (i, j), k in LIMB_JOINT.items():
                    self.S[K.S_QREF + k] = self.p.theta0(i, j)
        self._refresh_derived()
        if self._ready:
            self._gains_changed()

    def _refresh_derived(self) -> None:
        """Derived values (Eq. 8) and the parameter part of S."""
        p = self.p
        if not self._ready:
            wi = _waist_inertias(self.p, self.td, self._q_standing())
            computed = _kappa0_of_mode(p, self.td, self._q_standing(), self.S, wi)
            self.kappa0 = p.kappa0_scale * (computed if math.isnan(p.kappa0_set) else p.kappa0_set)
            self.waist_info = wi
        w = 2 * math.pi * p.f
        kw, sw = self.kappa0 * w * w, 2 * self.kappa0 * p.zeta0 * w     # Eq. (8)
        S = self.S
        S[K.S_KP + IDX_WAIST], S[K.S_KD + IDX_WAIST] = kw, sw            # Eq. (A6)
        for (i, j), k in LIMB_JOINT.items():
            S[K.S_KP + k], S[K.S_KD + k] = p.kappa(i, j), p.sigma(i, j)  # Eq. (4)
        S[K.S_K:K.S_K + 3] = (p.K_TL_x, p.K_TL_y, p.K_TL_z)              # Eq. (A8)
        S[K.S_D:K.S_D + 3] = (p.D_TL_x, p.D_TL_y, p.D_TL_z)
        S[K.S_CONTACT_ON] = p.contact_on
        vi = self._vindex
        self.V[vi["kappa0"]], self.V[vi["kappa_w"]], self.V[vi["sigma_w"]] = self.kappa0, kw, sw
        self.V[vi["kappa0_free"]] = self.waist_info["kappa0"]
        self.V[vi["kappa0_ground"]] = self.waist_info["kappa0_ground"]
        self.V[vi["total_mass"]] = self.td.total_mass
        for (i, j) in LIMB_JOINT:
            self.V[vi[f"kappa_{i}_{j}"]] = p.kappa(i, j)
            self.V[vi[f"sigma_{i}_{j}"]] = p.sigma(i, j)
            self.V[vi[f"theta0_{i}_{j}"]] = p.theta0(i, j)
        S[K.S_FALL] = p.fall_height
        S[K.S_MODE] = p.contact_mode

    def _q_standing(self) -> np.ndarray:
        """Nominal standing posture (IK angles, waist 0): where kappa0 is evaluated."""
        q = np.zeros(NQ)
        for (i, j), k in LIMB_JOINT.items():
            q[k] = self.p.standing_angles(i)[j - 1]
        q[2] = self.p.hip_height0 - self.p.hip_z
        return q

    def _q0(self) -> np.ndarray:
        p = self.p
        q = np.zeros(NQ)
        for (i, j), k in LIMB_JOINT.items():
            q[k] = p.theta0(i, j)
        q[2] = p.hip_height0 - p.hip_z
        q[IDX_WAIST] = self._theta_w0
        return q

    # ---- lifecycle -------------------------------------------------------
    @property
    def hold(self) -> bool:
        """Contact mode "step": Eq. (A8) once per step at its start state, held over the step."""
        return self.p.contact_mode == CONTACT_MODES["step"]

    def _check_stability(self, p: BodyParams, where: str) -> None:
        """Contact mode "step": refuse contact gains outside the zero-order hold's stability bound
        (body_exudyn.stability, docs/body.md)."""
        if p.contact_mode != CONTACT_MODES["step"] or p.contact_on == 0.0:
            return
        msg = stability.check_hold(p, self.td, self._q_standing(), self.step_size)
        if msg:
            raise UnitError(self.name, where, msg)

    def _initialize_impl(self, step_size: float) -> None:
        self.td = _tree(self.p)
        self._ready = False
        self.step_size = step_size
        self._check_stability(self.p, "initialize")
        self._refresh_derived()
        q0 = self._q0()
        self.S[K.S_ASET:K.S_ASET + 4] = 0.0
        bv = boundary.views(self.B)
        bv["G"][:] = self.td.G
        bv["last"][:] = np.nan          # no targets sent to the integrator yet
        bv["flags"][:] = 0.0
        self.Iarr[:] = self.td.I
        self._bq, self._bqt = bv["q"], bv["qt"]
        self._eos = boundary.make_end_of_step(self.B, self.Iarr, self.Y, self.C)
        q, qt = self._build(step_size, q0)
        self._ready = True
        self._finish(q, qt, initial=True)

    def _build(self, step_size: float, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Create the integrator at (q0, q̇ = 0); return its initial (q, q̇)."""
        raise NotImplementedError

    def _advance(self) -> None:
        """One step n -> n+1 (targets in S, contact mode self.hold); the new q, q̇ into self._bq,
        self._bqt. Raises StepFailed for a solver error."""
        raise NotImplementedError

    def _gains_changed(self) -> None:
        """Tunable parameters changed after initialize (S holds the new gains)."""

    def _finish(self, q, qt, initial=False) -> None:
        self._bq[:] = q
        self._bqt[:] = qt
        self._status(self._eos(), initial)

    def _status(self, status: int, initial: bool = False) -> None:
        if status == 1:
            raise StepFailed(self.name, "nan", f"non-finite state at step {self.n + 1}")
        if status == 3:
            raise StepFailed(self.name, "diverged",
                             f"state blew up (|q| > 1e3 or |dq/dt| > 1e4) at step {self.n + 1}")
        if status == 4:
            raise StepFailed(self.name, "solver-error", f"mass matrix not positive definite at step {self.n + 1}")
        if status == 2 and not initial:
            low = K.lowest_point(self.Y)
            raise StepFailed(self.name, "fall",
                             f"body below fall_height={self.p.fall_height} m (lowest hip/COM/waist at "
                             f"{low:.4g} m) at t={(self.n + 1) * self.step_size:.4f} s")

    def _step_impl(self) -> None:
        self._advance()
        # one compiled call: anchors, outputs into V (Y view), contact flags, checks
        st = self._eos()
        if st != 0:
            self._status(st)

    def _terminate_impl(self) -> None:
        self._ready = False

    # ---- data exchange ---------------------------------------------------
    def _make_getter_impl(self, vs: list[Variable], out: np.ndarray):
        names = [v.name for v in vs]
        if vs and vs[0].type is B:
            C = self.C
            if names == [f"contact_{i}" for i in LIMBS]:
                def get_contacts():
                    out[:] = C  # the four flags in order: a slice copy
                get_contacts.native = lambda: (native.copy(C, np.arange(4), out, np.arange(4)),)
                return get_contacts
            idx = np.array([self._cindex[n] for n in names], dtype=np.intp)
            take = np.take

            def get_bool():
                take(C, idx, out=out, mode="clip")  # mode clip: no temporary buffer
            get_bool.native = lambda: (native.copy(C, idx, out, np.arange(len(out))),)
            return get_bool
        if any(n in self._sindex for n in names):  # inputs (targets) read back from S: a slow path
            src = [(self.S, self._sindex[n]) if n in self._sindex else (self.V, self._vindex[n]) for n in names]

            def get_mixed():
                for k, (arr, i) in enumerate(src):
                    out[k] = arr[i]
            return get_mixed
        idx = np.array([self._vindex[n] for n in names], dtype=np.intp)
        V = self.V
        take = np.take

        def get_real():
            take(V, idx, out=out, mode="clip")  # mode clip: no temporary buffer
        get_real.native = lambda: (native.copy(V, idx, out, np.arange(len(out))),)
        return get_real

    def _input_buffer(self, vs: list[Variable]) -> np.ndarray | None:
        """The eight targets in S order: the setter's buffer is S itself, so whoever fills it (the
        controller's getter, in the master) writes straight into what the step sends to the integrator."""
        sidx = [self._sindex[v.name] for v in vs]
        if sidx == list(range(sidx[0], sidx[0] + len(sidx))) if sidx else False:
            return self.S[sidx[0]:sidx[0] + len(sidx)]
        return None

    def _make_setter_impl(self, vs: list[Variable], buf: np.ndarray):
        sidx = np.array([self._sindex[v.name] for v in vs], dtype=np.intp)
        S = self.S
        if np.shares_memory(buf, S):
            def set_in_place():  # the buffer is part of S (_input_buffer): nothing to send
                pass
            set_in_place.native = lambda: ()
            return set_in_place
        put = np.put

        def set_inputs():
            # targets go straight into S, which the step sends to the integrator (Eq. 4)
            put(S, sidx, buf)
        set_inputs.native = lambda: (native.copy(buf, np.arange(len(buf)), S, sidx),)
        return set_inputs

    # ---- extras for tests and diagnostics -------------------------------
    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qt) copies of the current generalized coordinates/velocities."""
        return self.Y[K.Y_Q:K.Y_Q + NQ].copy(), self.Y[K.Y_QT:K.Y_QT + NQ].copy()

    def energy(self) -> float:
        """Kinetic + gravitational + PD/waist spring energy (contact excluded); conservative
        when all sigma, zeta0 are 0 and contact is off."""
        q, qt = self.coordinates()
        td = self.td
        return float(K.energy(q, qt, td.I, td.G, td.com, td.mass, td.inertia, td.gvec, self.S,
                              np.zeros(K.W_LEN)))
