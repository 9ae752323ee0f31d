"""The study kinds, by name: :func:`kinds` maps ``[study] kind`` to the :class:`Kind` that expands it.

Loading a study (quadruped.study.load) looks its kind up here and imports no kind: each kind's
module registers itself (:func:`register`) when imported, and the registry imports the modules
named in :data:`MODULES` (as units and observers are named by import path) the first time the
kinds are asked for. A new kind is one module and its line in MODULES. The kinds' modules are not
imported with the application, only when a study is loaded: the identification kinds bring SALib,
optuna and the batch machinery with them.
"""
from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from typing import Any, ClassVar

from cosim.config import RunConfig

#: the modules that define the study kinds, in the order the kinds are listed (in error messages,
#: in the documentation): importing one registers its kinds
MODULES = ("quadruped.study.kinds.single", "quadruped.study.kinds.grid", "quadruped.study.kinds.ramp",
           "quadruped.study.kinds.return_map", "quadruped.study.kinds.nested", "quadruped.identify.kinds")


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


#: every registered kind, by name, as registered
KINDS: dict[str, Kind] = {}


def register(kind: Kind) -> Kind:
    """Add ``kind`` to KINDS under its name (a second kind of the same name is a programming error)."""
    if kind.name in KINDS and type(KINDS[kind.name]) is not type(kind):
        raise ValueError(f"study kind {kind.name!r} registered twice ({type(KINDS[kind.name]).__name__}, "
                         f"{type(kind).__name__})")
    KINDS[kind.name] = kind
    return kind


def kinds() -> dict[str, Kind]:
    """Every kind by name, in the order of MODULES (a kind registered from elsewhere last), with every
    module of MODULES imported first."""
    for m in MODULES:
        importlib.import_module(m)  # once per process: a module imported before is looked up

    def rank(k: Kind) -> int:
        mod = type(k).__module__
        return MODULES.index(mod) if mod in MODULES else len(MODULES)
    return {k.name: k for k in sorted(KINDS.values(), key=rank)}
