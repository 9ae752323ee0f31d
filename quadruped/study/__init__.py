"""Study files (TOML): parse, validate, and expand into typed run configurations (cosim.config).

Three steps, each with its own errors naming the file and the field (:class:`StudyError`):

1. **parse** (:func:`parse_study`, quadruped.study.schema): TOML, the schema of every table and
   key ([quick.*] included), finite numbers;
2. **validate** (:func:`load_study`, quadruped.study.load): the system (quadruped.study.system:
   units named in the study or the default quadruped system of ``quadruped/system.toml``; FMUs
   found or built), the values (whole numbers of steps, sweep ranges, durations), for the full
   study and its quick variant alike;
3. **expand** (:func:`expand`): one :class:`cosim.config.RunConfig` per run, in the order of the
   file's lists, by the kind registered under the study's ``kind`` (quadruped.study.registry; the
   kinds: quadruped.study.kinds and quadruped.identify.kinds).

A study names its units in ``[units.NAME]`` (``type = "module:Class"`` or ``fmu = "..."``), or in
the short form ``[NAME]``; their parameters in ``[NAME.parameters]``. ``[[connections]]`` adds
connections (one into an input that the default system already feeds replaces that one); a study
that adds units gives ``[study] order``.
"""
from ..paper import initial_phases
from .errors import StudyError
from .kinds.draft import DEFAULT_TIMESERIES, VIRTUAL
from .load import BODY_STABLE_STEP_S, MAX_RUN_DURATION_S, Study, deep_merge, expand, load_study, study_with_runs
from .registry import KINDS, Kind, kinds
from .schema import parse_study
from .system import SYSTEM_FILE, SystemDef, UnitDef, base_system, default_system, quadruped_connections, resolve_system

__all__ = ["BODY_STABLE_STEP_S", "DEFAULT_TIMESERIES", "KINDS", "Kind", "MAX_RUN_DURATION_S", "SYSTEM_FILE", "Study",
           "StudyError", "SystemDef", "UnitDef", "VIRTUAL", "base_system", "deep_merge", "default_system", "expand",
           "initial_phases", "kinds", "load_study", "parse_study", "quadruped_connections", "resolve_system",
           "study_with_runs"]
