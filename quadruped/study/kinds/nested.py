"""``kind = "nested"``: an inner ramp or return map (its own table, [ramp] or [return_map]) at every
value of the ``[nested.parameters]`` (body parameters or composites): how the transition moves as
the body changes (Fig. 8). The inner kinds are the registered kinds that can be nested."""
from __future__ import annotations

from ..errors import StudyError
from ..registry import kinds, register
from . import draft as D


class NestedKind(D.DraftKind):
    name = "nested"
    table = "nested"
    schema = {"inner": str, "parameters": dict}
    replaced_whole = ("parameters",)

    def drafts(self, study, base: D.Draft) -> list[D.Draft]:
        p, data = study.path, study.data
        n = data.get("nested", {})
        inner = n.get("inner", "ramp")
        if inner not in data:
            raise StudyError(p, f"[{inner}]", f"a nested study with inner = '{inner}' needs a [{inner}] table")
        drafts = []
        for full, vals in n.get("parameters", {}).items():
            unit, name = D.split_name(study, f"nested.parameters.{full}", full, composite=True)
            nvals = D.sweep_values(p, f"nested.parameters.{full}", full, vals)
            D.check_swept_values(p, f"nested.parameters.{full}", unit, name, nvals)
            for v in nvals:
                b = base.copy()
                D.set_fixed(study, b, unit, name, v)
                b.meta.update(nested_parameter=full, nested_value=v)
                drafts += self.inner_kind(study, inner).table_drafts(study, b, data[inner], inner)
        if not drafts:
            raise StudyError(p, "nested.parameters", "needs at least one 'body.NAME' = [values]")
        return drafts

    @staticmethod
    def inner_kind(study, inner: str) -> D.NestableKind:
        known = kinds()
        kind = known.get(inner)
        if not isinstance(kind, D.NestableKind):
            can = " or ".join(f"'{k}'" for k, v in known.items() if isinstance(v, D.NestableKind))
            raise StudyError(study.path, "nested.inner", f"must be {can}, got {inner!r}")
        return kind


NESTED = register(NestedKind())
