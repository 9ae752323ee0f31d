"""Identifying a model: global sensitivity analysis (SALib) and calibration (optuna) as study kinds.

Both evaluate **metrics** (quadruped.metrics) at parameter sets. An evaluation of a parameter set
is the metrics' runs (ordinary runs of the study machinery: the same units, recorders and
analysis as every study) with those parameters fixed; runs shared by several metrics are run once.

* ``kind = "sensitivity"``: SALib draws the parameter sets (Morris elementary effects by default,
  Sobol as an option) over ``[sensitivity.parameters]`` (ranges, or lists of names for a
  categorical composite parameter); all evaluations form one batch (resumable, parallel); the
  analysis gives μ*, σ and a ranking per metric (sensitivity.parquet, samples.parquet).
* ``kind = "calibrate"``: optuna (TPE, CMA-ES or random) proposes parameter sets within
  ``[calibrate.parameters]`` (physical bounds); each trial's score is the weighted distance of its
  metrics to ``[calibrate.targets]``:

      D = sqrt( Σ_i w_i · e_i² / Σ_i w_i ),   e_i = (m_i − v_i) / tol_i   (circular for Δ13 metrics),

  with e_i = 10 for a metric that could not be measured (a fall, no transition), and |e_i| capped
  at 10 (a wrong gait counts no worse than a fall, so that no single target swamps the others). D ≤ 1 when every
  target is met on average; a target is met when |e_i| ≤ 1. Trials run ``batch`` at a time (ask and
  tell), each batch of evaluations one cosim batch in ``evaluations/batch-K/`` (resumable); the
  optimisation lives in ``optuna.journal`` in the results folder. Each batch's sampler is seeded
  with seed + K, so a killed and rerun calibration continues the same sequence of trials, and the
  trials do not depend on the number of workers.

The modules: ``space`` (the declared parameters), ``targets`` (what is wanted of the metrics, and
the distance D), ``evaluations`` (parameter sets as runs, and their metrics), ``sensitivity``,
``calibrate``, and ``kinds`` (the two study kinds, registered in quadruped.study.registry).
"""
from .calibrate import (CalibrationPlan, best_parameters, best_trial, calibration_plan, calibration_status,
                        calibration_table, parameter_snippet, run_calibration, write_best)
from .evaluations import Evaluations, evaluation_configs, metric_values, plan_evaluations
from .kinds import evaluations
from .sensitivity import SensitivityPlan, analyse_sensitivity, finish_sensitivity, sensitivity_batch, sensitivity_plan
from .space import IdentifyError, Space, parse_space, probe_params
from .targets import ANGLE_KINDS, MISSING_ERROR, Target, parse_targets, score, target_error

__all__ = ["ANGLE_KINDS", "CalibrationPlan", "Evaluations", "IdentifyError", "MISSING_ERROR", "SensitivityPlan", "Space",
           "Target", "analyse_sensitivity", "best_parameters", "best_trial", "calibration_plan", "calibration_status",
           "calibration_table", "evaluation_configs", "evaluations", "finish_sensitivity", "metric_values",
           "parameter_snippet", "parse_space", "parse_targets", "plan_evaluations", "probe_params", "run_calibration",
           "score", "sensitivity_batch", "sensitivity_plan", "target_error", "write_best"]
