"""body_numba.BodyUnit: the compiled twin of the body, behind the same contract as body_exudyn's."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from body_exudyn import boundary
from body_exudyn import kernels as K
from body_exudyn.base import BodyUnitBase
from body_exudyn.tree import LIMB_JOINT, NQ
from cosim import native
from cosim.ccall import entry_point
from cosim.unit import UnitError

from . import dynamics as D

assert D.B_S == boundary.B_S


class BodyUnit(BodyUnitBase):
    """The 15-DOF quadruped body (Aoi et al. 2011) as a compiled (numba) RK4 of the same tree.

    What it is for: fast searches, i.e. screening, calibration, many short runs, where a body step
    of ~10 µs instead of Exudyn's ~45 µs decides what can be afforded. The Exudyn body
    (``body_exudyn.BodyUnit``) stays the body of record: results to be reported are confirmed on it.

    Same contract as the Exudyn body: the same variables, parameters (``contact_mode`` included:
    "stage", contact at every RK stage, or "step", held over the step), outputs, initial state,
    checks and kernels (body_exudyn.kernels: kinematics, Eq. A8 contact with its anchor rule, the
    end of a step). The PD of Eq. (4) and the waist of Eqs. (A6), (8) are evaluated at every RK stage
    in Exudyn's arithmetic; the dynamics are body_numba.dynamics (RNEA, CRBA, sparse L^T L). No
    Exudyn model is built. It agrees with the Exudyn body to round-off per step (1e-15 in open loop;
    docs/body.md, The twin); a different body gives different results, so its identity differs."""

    def _source_dirs(self) -> list[Path]:
        return super()._source_dirs() + [Path(__file__).resolve().parent]

    def identity(self) -> dict:
        return {**super().identity(), "body": "body_numba: compiled RK4 twin of the Exudyn tree"}

    def _build(self, step_size: float, q0: np.ndarray):
        td = self.td
        if tuple(int(p) for p in td.parent) != D.LTL_PARENT:
            raise UnitError(self.name, "initialize", "the body tree's parent array is not the one "
                            "body_numba/_ltl_tree.py was generated for: run python -m body_numba.gen_ltl")
        self.T = T = np.zeros(D.T_LEN)
        self.X = T[D.T_X:D.T_X + 2 * NQ]
        self.X[:NQ] = q0
        T[D.T_G:D.T_G + K.G_LEN] = td.G
        T[D.T_D:D.T_D + D.D_LEN] = D.model_array(td)
        for a, dt, n in ((self.B, np.float64, boundary.B_LEN), (self.Iarr, np.int64, boundary.I_LEN),
                         (self.Y, np.float64, K.Y_LEN), (self.C, np.int32, K.NTIP)):
            assert a.dtype == dt and a.flags.c_contiguous and a.shape == (n,)
        self._keep = (T, self.B, self.Iarr, self.Y, self.C)
        self._args = (T.ctypes.data, self.B.ctypes.data, self.Iarr.ctypes.data, self.Y.ctypes.data,
                      self.C.ctypes.data)
        self._ep = entry_point(D.step_packed, "int64(intp, intp, intp, intp, intp, int64, float64, int64)")
        self._h = float(step_size)
        return self.X[:NQ].copy(), self.X[NQ:].copy()

    def _step_impl(self) -> None:
        # one compiled call: the step (targets and gains from S) and the end of the step
        aT, aB, aI, aY, aC = self._args
        st = self._ep(aT, aB, aI, aY, aC, self.n + 1, self._h, 1 if self.hold else 0)
        if st != 0:
            self._status(st)

    def _native_step_impl(self) -> native.NativeOp:
        # the same compiled call as _step_impl, for the master's compiled loop (cosim.native)
        aT, aB, aI, aY, aC = self._args
        return native.NativeOp(native.cfunc_address(D.step_op), native.context(aT, aB, aI, aY, aC, self._h),
                               self._status, self._keep)

    def run_targets(self, targets: np.ndarray) -> tuple[int, int]:
        """Steps with targets[m] (the 8 limb targets, order theta_ref_1_1 .. theta_ref_4_2) before
        step m, all in one compiled call (open-loop replay). Returns (steps done, status)."""
        limb_k = np.array([LIMB_JOINT[(i, j)] for i in (1, 2, 3, 4) for j in (1, 2)], dtype=np.int64)
        aT, aB, aI, aY, aC = self._args
        done, st = D.run_packed(aT, aB, aI, aY, aC, self.n, self._h, 1 if self.hold else 0,
                                np.ascontiguousarray(targets, dtype=np.float64), limb_k)
        self.n += int(done)
        if st != 0:
            self._status(st)
        return int(done), int(st)

