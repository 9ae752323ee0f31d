"""``kind = "grid"``: one run of the study's duration for every combination of the ``[grid.parameters]``
values (unit parameters or composites) and every initial Δ13."""
from __future__ import annotations

from ..registry import register
from . import draft as D


class GridKind(D.DraftKind):
    name = "grid"
    table = "grid"
    schema = {"parameters": dict, "initial_delta_13": list}
    replaced_whole = ("parameters",)
    needs_duration = True

    def initial_deltas(self, data: dict) -> list:
        return [(f"grid.initial_delta_13[{i}]", v)
                for i, v in enumerate(data.get("grid", {}).get("initial_delta_13", []) or [])]

    def drafts(self, study, base: D.Draft) -> list[D.Draft]:
        p = study.path
        axes = []
        for full, vals in study.data.get("grid", {}).get("parameters", {}).items():
            unit, name = D.split_name(study, f"grid.parameters.{full}", full, composite=True)
            axes.append((unit, name, D.sweep_values(p, f"grid.parameters.{full}", full, vals)))
            D.check_swept_values(p, f"grid.parameters.{full}", unit, name, axes[-1][2])
        drafts = []
        for d13 in D.deltas_of(study, "grid", "initial_delta_13"):
            combos = [[]]
            for unit, name, vals in axes:
                combos = [c + [(unit, name, v)] for c in combos for v in vals]
            for combo in combos:
                d = D.with_initial(study, base, d13)
                for unit, name, v in combo:
                    D.set_fixed(study, d, unit, name, v)
                drafts.append(d)
        return drafts


GRID = register(GridKind())
