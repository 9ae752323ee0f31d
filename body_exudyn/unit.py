"""BodyUnit: the Exudyn quadruped body as a co-simulation unit (cosim.unit.Unit contract).

The body of record: Exudyn's ObjectKinematicTree (minimal coordinates) stepped by its explicit
RK44. Eq. (4) and Eqs. (A6), (8) are the tree's built-in P/D control; the contact of Eq. (A8) is a
force user function at every RK stage (contact_mode "stage") or the tree's jointForceVector set
once per step (contact_mode "step"); docs/body.md.
"""
from __future__ import annotations

import numpy as np

from cosim.unit import StepFailed, UnitError

from . import boundary
from .base import BodyUnitBase
from .model import NQ, ExudynModel


class BodyUnit(BodyUnitBase):
    """15-DOF two-body quadruped (Aoi et al. 2011) in Exudyn, RK4, one step per call.

    ``BodyUnit(name="body", *, exudyn_sensors=False, **parameter_values)``; parameters may also be
    set with ``set_parameters`` before ``initialize`` (tunable ones also between steps)."""

    def __init__(self, name: str = "body", *, exudyn_sensors: bool = False, **params: float):
        self._sensors = exudyn_sensors   # test aid: add Exudyn SensorKinematicTree at tips/hips
        self.model: ExudynModel | None = None
        super().__init__(name, **params)

    def identity(self) -> dict:
        """The contract's identity plus the version of Exudyn, which computes the dynamics."""
        from cosim.identity import package_version
        return {**super().identity(), "exudyn": package_version("exudyn")}

    def _build(self, step_size: float, q0: np.ndarray):
        self.model = None
        try:
            self.model = m = ExudynModel(self.p, step_size, q0, np.zeros(NQ), self.B, self.Iarr, self.td,
                                         sensors=self._sensors, hold=self.hold)
        except Exception as e:  # pragma: no cover - Exudyn model errors
            raise UnitError(self.name, "initialize", f"Exudyn model could not be built: {e}") from e
        self._pre, self._offsets, self._force = boundary.make_pre_step(self.B, self.Iarr, self.hold)
        self._sop, self._otree = m.mbs.SetObjectParameter, m.oTree
        return m.coordinates()

    def _gains_changed(self) -> None:
        if self.model is not None:
            self.model.set_gains(self.S)

    def _advance(self) -> None:
        m = self.model
        # targets (Eq. 4) and, in contact mode "step", J^T lambda of the start state (Eqs. A8, A9)
        # into the tree's vectors, each only when it changed
        fl = self._pre()
        if fl & 1:
            self._sop(self._otree, "jointPositionOffsetVector", self._offsets)
        if fl & 2:
            self._sop(self._otree, "jointForceVector", self._force)
        try:
            m.step(self.n + 1)
        except Exception as e:
            raise StepFailed(self.name, "solver-error", str(e)) from None
        q, qt = m.coordinates()
        self._bq[:] = q
        self._bqt[:] = qt

    def _terminate_impl(self) -> None:
        super()._terminate_impl()
        self.model = None
