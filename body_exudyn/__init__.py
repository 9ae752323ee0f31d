"""Exudyn body unit: the 15-DOF two-body quadruped of Aoi, Yamashita & Tsuchiya, PRE 83, 061909 (2011).

Public API: :class:`BodyUnit` (a :class:`cosim.unit.Unit`) and :class:`BodyParams`.
See docs/body.md.
"""
from .params import BodyParams
from .unit import BodyUnit

__all__ = ["BodyUnit", "BodyParams"]
