"""Exudyn body unit: the 15-DOF two-body quadruped of Aoi, Yamashita & Tsuchiya, PRE 83, 061909 (2011).

Public API: :class:`BodyUnit` (a :class:`cosim.unit.Unit`) and :class:`BodyParams`.
See docs/body.md. ``BodyUnit`` is imported on first use (PEP 562), so that the modules without
Exudyn (params, tree, kernels, base, boundary, stability; body_numba builds on them) import
without importing Exudyn.
"""
from .params import BodyParams

__all__ = ["BodyUnit", "BodyParams"]


def __getattr__(name: str):
    if name == "BodyUnit":
        from .unit import BodyUnit
        return BodyUnit
    raise AttributeError(f"module 'body_exudyn' has no attribute {name!r}")
