"""The study kinds, by name: ``KINDS`` maps ``[study] kind`` to the :class:`Kind` that expands it.

Loading a study (quadruped.study.load) looks its kind up here and imports no kind: each kind's
module registers itself (:func:`register`) — the five of quadruped.study.kinds and the two of
quadruped.identify.kinds — and quadruped/kinds.py imports them all, once, when the application is
imported. A new kind is one module and its line in quadruped/kinds.py.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

from cosim.config import RunConfig


class Kind(ABC):
    """One kind of study: what its table looks like, and how a study of it becomes its runs."""

    #: the name in ``[study] kind``
    name: ClassVar[str]
    #: the kind's own TOML table ("" for none) and the type of each of its keys (the schema check)
    table: ClassVar[str] = ""
    schema: ClassVar[dict[str, Any]] = {}
    #: keys of the table that a ``[quick]`` variant replaces whole instead of merging into (axes, boxes)
    replaced_whole: ClassVar[tuple[str, ...]] = ()
    #: whether the study must give ``[study] duration_s`` (every run lasts it)
    needs_duration: ClassVar[bool] = False

    @abstractmethod
    def configs(self, study) -> list[RunConfig]:
        """The study's independent runs, in a fixed order (the order of the file's lists); a problem is
        a StudyError naming the file and the field."""

    def initial_deltas(self, data: dict) -> list[tuple[str, Any]]:
        """(field, value) of every initial Δ13 the kind's table gives (checked against [0, 2π))."""
        return []


#: every registered kind, by name, in the order of registration
KINDS: dict[str, Kind] = {}


def register(kind: Kind) -> Kind:
    """Add ``kind`` to KINDS under its name (a second kind of the same name is a programming error)."""
    if kind.name in KINDS and type(KINDS[kind.name]) is not type(kind):
        raise ValueError(f"study kind {kind.name!r} registered twice ({type(KINDS[kind.name]).__name__}, "
                         f"{type(kind).__name__})")
    KINDS[kind.name] = kind
    return kind
