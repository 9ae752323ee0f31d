"""The parameters an identification declares: numeric ranges [low, high] (physical bounds) or the
choices of a categorical composite parameter (quadruped.parameters), and the errors of its tables."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import parameters as P


class IdentifyError(ValueError):
    def __init__(self, fld: str, message: str):
        self.field, self.message = fld, message
        super().__init__(f"{fld}: {message}")


@dataclass(frozen=True)
class Space:
    """The declared parameters: numeric ranges [low, high] or categorical choices."""
    names: list[str]
    bounds: list[tuple[float, float] | None]
    choices: list[tuple | None]

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        """A point of the unit-free sample space (numbers; a categorical in [0, 1]) as parameter values."""
        out = {}
        for name, v, b, c in zip(self.names, x, self.bounds, self.choices):
            if c is not None:
                # the Morris levels 0, 1/3, 2/3, 1 (levels = 4) spread over the choices
                out[name] = c[int(round(float(v) * (len(c) - 1)))]
            else:
                out[name] = float(v)
        return out

    def salib_problem(self) -> dict:
        return {"num_vars": len(self.names), "names": list(self.names),
                "bounds": [list(b) if b is not None else [0.0, 1.0] for b in self.bounds]}


def parse_space(table: Any, where: str, units: set[str]) -> Space:
    if not isinstance(table, dict) or not table:
        raise IdentifyError(where, "needs at least one \"unit.name\" = [low, high] (or a list of choices)")
    names, bounds, choices = [], [], []
    for name, v in table.items():
        fld = f"{where}.{name}"
        unit = name.split(".", 1)[0]
        if name.count(".") != 1 or (unit not in units and not P.is_composite(name)):
            raise IdentifyError(fld, f"must be 'UNIT.NAME' with UNIT one of {', '.join(sorted(units))}, or a "
                                     f"composite ({', '.join(P.COMPOSITES)})")
        comp = P.COMPOSITES.get(name)
        if comp is not None and comp.choices:
            if not isinstance(v, list) or len(v) < 2 or any(x not in comp.choices for x in v):
                raise IdentifyError(fld, f"a categorical parameter: a list of at least two of "
                                         f"{', '.join(comp.choices)}, got {v!r}")
            names.append(name), bounds.append(None), choices.append(tuple(v))
            continue
        if (not isinstance(v, list) or len(v) != 2 or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                                          for x in v) or not v[0] < v[1]
                or not all(math.isfinite(x) for x in v)):
            raise IdentifyError(fld, f"must be [low, high] with low < high, got {v!r}")
        names.append(name), bounds.append((float(v[0]), float(v[1]))), choices.append(None)
    return Space(names, bounds, choices)


def probe_params(space: Space) -> dict[str, Any]:
    """The middle of the box (first choice of a categorical): the evaluation `cosim validate` builds."""
    return {n: (c[0] if c is not None else 0.5 * (b[0] + b[1])) for n, b, c in zip(space.names, space.bounds,
                                                                                   space.choices)}
