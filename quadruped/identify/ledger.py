"""The trial ledger: a calibration's trials as one small JSON file, so that a calibration longer than
one machine's life can be continued on another.

Why: the optuna journal lives in the results folder, and a results folder does not outlive the
machine it was computed on. A 300-trial calibration takes many hours; the ledger is its summary, small
enough to commit (the trials' parameters, scores and measured metrics, no time series), and exact
enough to continue from: floats are written as their shortest round-trip repr, so a journal seeded
from the ledger holds the same trials, bit for bit, and the sampler's next proposals are the ones an
uninterrupted calibration would make (each batch's sampler is seeded by its batch number).

``cosim run`` rewrites ``trials.json`` in the results folder after every batch (nothing told is
lost); ``[calibrate] resume_from = "FILE"`` (relative to the study file) seeds a new folder's journal
from such a file. The ledger carries the calibration's identity and is refused when it differs (its
trials would be stale): another model, other scoring code, another [calibrate] table or another
study."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .space import IdentifyError, Space

LEDGER_FILE = "trials.json"
FORMAT = "quadruped-calibration-ledger/1"


def _distributions(space: Space) -> dict:
    from optuna.distributions import CategoricalDistribution, FloatDistribution
    return {n: CategoricalDistribution(list(c)) if c is not None else FloatDistribution(b[0], b[1])
            for n, b, c in zip(space.names, space.bounds, space.choices)}


def ledger_rows(ostudy) -> list[dict[str, Any]]:
    """Every trial told or queued, in trial order: number, state, params, value, user attributes."""
    import optuna
    State = optuna.trial.TrialState
    rows = []
    for t in sorted(ostudy.get_trials(deepcopy=False), key=lambda t: t.number):
        if t.state not in (State.COMPLETE, State.FAIL, State.WAITING):
            continue  # a RUNNING trial is re-asked from the journal it lives in, never from a ledger
        rows.append({"number": t.number, "state": t.state.name, "params": dict(t.params),
                     "value": t.value, "user_attrs": dict(t.user_attrs)})
    return rows


def write_ledger(ostudy, identity: dict, path: Path) -> Path:
    """The ledger of ``ostudy``, written atomically (a kill leaves the previous one whole)."""
    head = {"format": FORMAT, "identity": json.loads(json.dumps(identity, default=str))}
    # one trial per line: a continued calibration's ledger differs from the last one by added lines
    lines = [json.dumps(r, sort_keys=True, separators=(",", ":")) for r in ledger_rows(ostudy)]
    text = json.dumps(head, sort_keys=True)[:-1] + ', "trials": [\n' + ",\n".join(lines) + "\n]}\n"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path


def identity_differences(old: dict, new: dict, scoring_modules: tuple[str, ...] = ()) -> list[str]:
    """What differs between two calibration identities (as JSON), each as a reason a user can act on;
    one wording for the calibration folder's check and the ledger's."""
    new = json.loads(json.dumps(new, default=str))
    why = []
    if old.get("study") != new.get("study"):
        why.append(f"study '{old.get('study')}' is not '{new.get('study')}'")
    if old.get("calibrate") != new.get("calibrate"):
        why.append("the [calibrate] table changed")
    if old.get("scoring") != new.get("scoring"):
        why.append("the scoring changed (the code that turns runs into metrics and scores"
                   + (": " + ", ".join(scoring_modules) if scoring_modules else "") + ")")
    if old.get("probe_run_ids") != new.get("probe_run_ids"):
        why.append("the model changed (units' code, FMUs, defaults or the orchestrator: the probe "
                   "evaluation's runs have other identities)")
    return why


def read_ledger(path: Path, identity: dict, where: str,
                scoring_modules: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """The trials of the ledger at ``path``; an IdentifyError naming ``where`` if it is missing,
    unreadable, or from a calibration with another identity."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise IdentifyError(where, f"{path}: cannot be read ({e.strerror or e})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise IdentifyError(where, f"{path}: not a trial ledger ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("trials"), list):
        raise IdentifyError(where, f"{path}: not a trial ledger (no \"format\": \"{FORMAT}\")")
    mine = json.loads(json.dumps(identity, default=str))
    old = doc.get("identity", {})
    if old != mine:
        why = "; ".join(identity_differences(old, mine, scoring_modules)) or "different"
        raise IdentifyError(where, f"{path}: its trials were computed under another identity ({why}); "
                                   f"they would be stale")
    numbers = [r.get("number") for r in doc["trials"]]
    if numbers != list(range(len(numbers))):
        raise IdentifyError(where, f"{path}: its trials are not numbered 0..{len(numbers) - 1} in order")
    return doc["trials"]


def seed_journal(ostudy, rows: list[dict[str, Any]], space: Space, where: str) -> int:
    """Add the ledger's trials that the journal lacks; returns how many were added.

    The journal's own trials must be the ledger's first ones (the same numbers, states and params):
    a journal that went another way is refused rather than mixed."""
    import optuna
    State = optuna.trial.TrialState
    have = sorted(ostudy.get_trials(deepcopy=False), key=lambda t: t.number)
    for t, r in zip(have, rows):
        if t.state == State.RUNNING or t.state.name != r["state"] or dict(t.params) != r["params"]:
            raise IdentifyError(where, f"the results folder's journal has trial {t.number} other than the "
                                       f"ledger's; use another --out to continue from the ledger")
    if len(have) > len(rows):
        return 0
    dists = _distributions(space)
    for r in rows[len(have):]:
        if r["state"] == "WAITING":
            ostudy.enqueue_trial(r["params"])
            continue
        if set(r["params"]) != set(dists):
            raise IdentifyError(where, f"trial {r['number']} of the ledger sets {sorted(r['params'])}, not the "
                                       f"parameters of [calibrate.parameters]")
        ostudy.add_trial(optuna.trial.create_trial(
            state=State[r["state"]], params=r["params"], distributions={n: dists[n] for n in r["params"]},
            value=r["value"] if r["state"] == "COMPLETE" else None, user_attrs=r["user_attrs"]))
    return len(rows) - len(have)
