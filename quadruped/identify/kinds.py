"""The identification kinds as study kinds: ``sensitivity`` and ``calibrate``, registered in
quadruped.study.registry.KINDS (registry.MODULES names this module). A study of either kind
expands into its evaluations' runs: every sample's (sensitivity), or the probe parameter set's
(calibrate, whose trials are planned as they are asked)."""
from __future__ import annotations

from cosim.config import RunConfig

from ..study.errors import StudyError
from ..study.registry import Kind, register
from .calibrate import probe_evaluations
from .evaluations import Evaluations
from .sensitivity import sensitivity_evaluations
from .space import IdentifyError


class IdentifyKind(Kind):
    """A kind whose runs are evaluations of parameter sets."""

    def configs(self, study) -> list[RunConfig]:
        try:
            return self.evaluations(study).configs
        except IdentifyError as e:
            raise StudyError(study.path, e.field, e.message) from None

    def evaluations(self, study) -> Evaluations:
        raise NotImplementedError


class SensitivityKind(IdentifyKind):
    name = "sensitivity"
    table = "sensitivity"
    schema = {"method": str, "trajectories": int, "levels": int, "seed": int, "parameters": dict,
              "metrics": (dict, str), "search_body": str}
    replaced_whole = ("parameters", "metrics")

    def evaluations(self, study) -> Evaluations:
        return sensitivity_evaluations(study)


class CalibrateKind(IdentifyKind):
    name = "calibrate"
    table = "calibrate"
    schema = {"sampler": str, "trials": int, "batch": int, "seed": int, "parameters": dict,
              "targets": (dict, str), "search_body": str, "rescore_best": int, "start": list,
              "resume_from": str}
    replaced_whole = ("parameters", "targets", "start")

    def evaluations(self, study) -> Evaluations:
        return probe_evaluations(study)


SENSITIVITY = register(SensitivityKind())
CALIBRATE = register(CalibrateKind())


def evaluations(study) -> Evaluations:
    """The study's evaluations: every Morris/Sobol sample (sensitivity), or the probe parameter set,
    the middle of the box (calibrate: what ``cosim validate`` builds and what identifies the folder)."""
    kind = SENSITIVITY if study.kind == "sensitivity" else CALIBRATE
    return kind.evaluations(study)
