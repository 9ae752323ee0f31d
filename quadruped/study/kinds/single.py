"""``kind = "single"``: one run of the study's duration from its parameters and initial phases."""
from __future__ import annotations

from ..registry import register
from . import draft as D


class SingleKind(D.DraftKind):
    name = "single"
    needs_duration = True

    def drafts(self, study, base: D.Draft) -> list[D.Draft]:
        return [base]


SINGLE = register(SingleKind())
