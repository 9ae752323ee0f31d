"""Exudyn ObjectKinematicTree model of the 15-DOF two-body quadruped (paper Sec. II A, Appendix).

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

Front-body orientation A = Rz(psi) Rx(phi) Ry(theta): 3-1-2 Euler angles as in the
paper (Appendix), with euler_1 = roll (about x), euler_2 = pitch (about y),
euler_3 = yaw (about z); the rotation sequence is yaw, then roll, then pitch.
"""
from __future__ import annotations

import os

import numpy as np

import contextlib  # noqa: E402
import io  # noqa: E402

os.environ.setdefault("EXUDYN_MODULE", "fast")  # exudynCPPfast: no range checks
# Exudyn prints two notes on import (the fast module has no range checks): in every process, and
# once per Dask worker. What it would say is documented in docs/body.md; keep the terminal clean.
with contextlib.redirect_stdout(io.StringIO()):
    import exudyn as exu  # noqa: E402
import exudyn.itemInterface as eii  # noqa: E402

from . import boundary  # noqa: E402
from . import kernels as K  # noqa: E402
from .params import BodyParams  # noqa: E402

from .tree import HIP_LINK, IDX_WAIST, LIMB_JOINT, NQ, TIP_LINK, TreeData  # noqa: E402,F401


class ExudynModel:
    """Builds the mbs and the explicit RK4 solver; one call of :meth:`step` advances one step.

    The PD of Eq. (4) and the waist of Eqs. (A6), (8) are the tree's built-in control,
    f_PD = P (u_o - q) + D (v_o - q_t) (Exudyn's CObjectKinematicTree), exact at every RK stage:
    P = jointPControlVector (kappa_ij, kappa_w), D = jointDControlVector (sigma_ij, sigma_w),
    u_o = jointPositionOffsetVector (the targets theta*_ij, set once per step), v_o =
    jointVelocityOffsetVector = 0. The contact (Eqs. A8, A9): ``hold`` False (contact mode
    "stage") a force user function at every RK stage; ``hold`` True ("step") the tree's
    jointForceVector, set once per step (:meth:`set_vector`).

    ``B`` and ``I`` are the packed buffers of body_exudyn.boundary (q, q̇, F, S, W, G; the tree's
    integer layout): the user function reads and writes only them."""

    def __init__(self, p: BodyParams, h: float, q0: np.ndarray, qt0: np.ndarray,
                 B: np.ndarray, I: np.ndarray, td: TreeData, sensors: bool = False, hold: bool = False):
        self.td, self.h, self.hold = td, h, hold
        v = boundary.views(B)
        self.B, self.I, self.S, self.W, self.F = B, I, v["S"], v["W"], v["F"]
        self.SC = exu.SystemContainer()      # keep the container alive as long as the mbs
        self.mbs = mbs = self.SC.AddSystem()
        nGeneric = mbs.AddNode(eii.NodeGenericODE2(numberOfODE2Coordinates=NQ,
                                               referenceCoordinates=[0.0] * NQ,
                                               initialCoordinates=list(q0),
                                               initialCoordinates_t=list(qt0)))
        jointTypes = [[exu.JointType.PrismaticX, exu.JointType.PrismaticY, exu.JointType.PrismaticZ,
                       exu.JointType.RevoluteX, exu.JointType.RevoluteY, exu.JointType.RevoluteZ][t]
                      for t in td.jt]
        S = self.S
        # Eqs. (A8), (A9) at every RK stage ("stage"), or none: jointForceVector ("step")
        uf = 0 if hold else boundary.make_contact_function(B, I)
        self._uf = uf
        self.oTree = mbs.AddObject(eii.ObjectKinematicTree(
            nodeNumber=nGeneric, gravity=list(td.gvec), baseOffset=[0.0, 0.0, 0.0],
            jointTypes=jointTypes, linkParents=list(td.parent),
            jointTransformations=exu.Matrix3DList([np.eye(3)] * NQ),
            jointOffsets=exu.Vector3DList([list(o) for o in td.off]),
            linkInertiasCOM=exu.Matrix3DList([m for m in td.inertia]),
            linkCOMs=exu.Vector3DList([list(c) for c in td.com]),
            linkMasses=list(td.mass),
            # Eq. (4) and Eq. (A6): all four vectors of length n (Exudyn reads P with the position
            # offset and D with the velocity offset, without checking their lengths in the fast module)
            jointPControlVector=[float(x) for x in S[K.S_KP:K.S_KP + NQ]],
            jointDControlVector=[float(x) for x in S[K.S_KD:K.S_KD + NQ]],
            jointPositionOffsetVector=[float(x) for x in S[K.S_QREF:K.S_QREF + NQ]],
            jointVelocityOffsetVector=[0.0] * NQ,
            jointForceVector=[0.0] * NQ,
            forceUserFunction=uf))
        self.nGeneric = nGeneric
        self.sensors = {}
        if sensors:  # Exudyn's own kinematics, for tests (tests/test_body_kinematics.py)
            OVT = exu.OutputVariableType
            for i, (lt, lh) in enumerate(zip(TIP_LINK, HIP_LINK), start=1):
                for key, link, loc, ovt in (("tip_pos", lt, td.tip_local[i - 1], OVT.Position),
                                            ("tip_vel", lt, td.tip_local[i - 1], OVT.Velocity),
                                            ("hip_pos", lh, [0.0, 0.0, 0.0], OVT.Position)):
                    self.sensors[(key, i)] = mbs.AddSensor(eii.SensorKinematicTree(
                        objectNumber=self.oTree, linkNumber=int(link), localPosition=list(loc),
                        outputVariableType=ovt, writeToFile=False, storeInternal=False))
        mbs.Assemble()
        ss = self.ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.numberOfSteps = 1
        ti.endTime = h
        ti.verboseMode = 0
        ti.explicit.computeEndOfStepAccelerations = False
        ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
        ss.solution.file.write = False
        ss.solution.sensors.active = False
        ss.show.computationTime = False
        ss.show.statistics = False
        # Explicit RK44 (classical RK4, paper Sec. II A) with fixed step h
        ti.solverType = exu.DynamicSolverType.RK44
        self.solver = exu.MainSolverExplicit()
        self.solver.InitializeSolver(mbs, ss)
        self.it = self.solver.it
        sd = mbs.systemData
        self._get_q, self._get_qt = sd.GetODE2Coordinates, sd.GetODE2Coordinates_t
        self._solve = self.solver.SolveSteps
        self._sop = mbs.SetObjectParameter

    def set_vector(self, name: str, values) -> None:
        """One of the tree's vectors (a list of n floats), e.g. jointPositionOffsetVector; read by
        Exudyn at every later RK stage, no re-assembly needed (it reads its parameters there)."""
        self._sop(self.oTree, name, values)

    def set_gains(self, S: np.ndarray) -> None:
        """P and D of the built-in control from S (Eq. 4 gains, Eq. 8 waist), after a parameter change."""
        self._sop(self.oTree, "jointPControlVector", [float(x) for x in S[K.S_KP:K.S_KP + NQ]])
        self._sop(self.oTree, "jointDControlVector", [float(x) for x in S[K.S_KD:K.S_KD + NQ]])

    def step(self, n_next: int) -> None:
        """Advance to t = n_next * h (time from the integer step count, never accumulated)."""
        it = self.it
        it.currentTime = (n_next - 1) * self.h
        it.endTime = n_next * self.h
        self._solve(self.mbs, self.ss)

    def coordinates(self):
        """(q, qt) of the current state (numpy, newly allocated). The tree's node holds all
        ODE2 coordinates of the system (reference coordinates are 0), so the system vectors are
        q and qt; systemData is cheaper than GetNodeOutput."""
        return self._get_q(), self._get_qt()
