"""The compiled twin of the body: the same 15-DOF tree, forces, contract and RK4 as
``body_exudyn.BodyUnit``, stepped by one compiled (numba) call, without Exudyn.

For fast searches (screening, calibration); Exudyn's body stays the body of record. A study
selects it with ``[units.body] type = "body_numba:BodyUnit"``. See docs/body.md, The twin.
"""
from .unit import BodyUnit

__all__ = ["BodyUnit"]
