"""Names a user probably meant: "did you mean" for an unknown field, parameter or variable.

An error that lists every valid name (hundreds of an FMU's variables on one line) hides the answer;
one that names the closest match and a few others, with how many more there are, points at it.
difflib's ratio finds the near misses (a typo, a missing character, a case slip)."""
from __future__ import annotations

import difflib
from typing import Iterable

#: how many valid names an error shows
SHOWN = 8


def close_matches(name: str, candidates: Iterable[str], n: int = 3) -> list[str]:
    """The candidates most like ``name``, best first: a case slip first, then those within 0.1 of the best
    difflib ratio (at least 0.6)."""
    cands = list(dict.fromkeys(candidates))
    folded = [c for c in cands if c.lower() == name.lower() and c != name]
    scored = sorted(((difflib.SequenceMatcher(None, name, c).ratio(), c) for c in cands if c not in folded),
                    key=lambda rc: -rc[0])
    near = [c for r, c in scored if r >= max(0.6, scored[0][0] - 0.1)] if scored else []
    return (folded + near)[:n]


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """" (did you mean 'X'?)" for the closest candidates, or ""."""
    best = close_matches(name, candidates)
    return f" (did you mean {' or '.join(repr(b) for b in best)}?)" if best else ""


def shortlist(name: str, candidates: Iterable[str], shown: int = SHOWN) -> str:
    """"a, b, ..., … (N more)": at most ``shown`` of the candidates, the ones closest to ``name`` first,
    then the others sorted."""
    cands = sorted(dict.fromkeys(candidates))
    best = close_matches(name, cands)
    listed = best + [c for c in cands if c not in best]
    more = len(listed) - shown
    return ", ".join(listed[:shown]) + (f", … ({more} more)" if more > 0 else "")


def unknown(kind: str, name: str, candidates: Iterable[str], shown: int = SHOWN) -> str:
    """"unknown KIND 'NAME' (did you mean 'X'?); valid: a, b, ... (N more)" with at most ``shown``
    valid names, the closest ones first."""
    cands = sorted(dict.fromkeys(candidates))
    if not cands:
        return f"unknown {kind} '{name}' (there are none)"
    return f"unknown {kind} '{name}'{did_you_mean(name, cands)}; valid: {shortlist(name, cands, shown)}"
