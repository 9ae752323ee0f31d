"""A folder of study folders, such as ``cosim reproduce`` writes (one folder per figure): the state of
each study, for ``cosim status DIR``.

A study is *done* when every run of its manifest is complete and ok, *failed* when every run is
complete and some failed, *pending* while some run is not complete (not run, incomplete, damaged),
*running* while a cosim process holds its folder. A reproduction's folder also lists the figures'
studies it has not started yet (``cosim reproduce`` runs them one after another). The states come
from the folders alone (no study is planned anew, so this stays quick); ``cosim status DIR/NAME``
says whether one study's results are still current.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cosim.batch import folder_status
from cosim.errors import CosimError
from cosim.results import study_folders

from .reproduce import STUDIES as REPRODUCED


@dataclass(frozen=True)
class StudyState:
    name: str
    state: str     # done, failed, running, pending, not started, unreadable
    detail: str


def _runs_state(sub: Path) -> StudyState:
    st = folder_status(sub)
    total = len(st["manifest"]["runs"])
    states = [s for s, _ in st["status"].values()]
    ok, failed = states.count("ok"), states.count("failed")
    incomplete = states.count("incomplete")
    pending = total - ok - failed
    detail = f"{ok} of {total} runs done" + (f", {failed} failed" if failed else "") + (
        f", {pending} pending" if pending else "") + (f" ({incomplete} incomplete)" if incomplete else "")
    if st["holder"]:
        return StudyState(sub.name, "running", f"{detail}; in use: {st['holder']}")
    if ok == total:
        return StudyState(sub.name, "done", detail)
    return StudyState(sub.name, "failed" if pending == 0 else "pending", detail)


def _calibration_state(sub: Path) -> StudyState:
    from .identify import calibration_status
    st = calibration_status(sub)
    detail = f"calibration: {st['complete']} of {st['trials']} trials complete"
    if st["holder"]:
        return StudyState(sub.name, "running", f"{detail}; in use: {st['holder']}")
    return StudyState(sub.name, "done" if st["complete"] >= st["trials"] else "pending", detail)


def studies_status(root: str | Path) -> list[StudyState]:
    """The state of every study folder directly under ``root`` (by name; a reproduction's studies not
    started yet after them); empty when ``root`` holds none."""
    root = Path(root)
    if not root.is_dir():
        return []
    subs = set(study_folders(root)) | {p for p in root.iterdir() if (p / "calibration.json").is_file()}
    rows = []
    for sub in sorted(subs):
        try:
            rows.append(_calibration_state(sub) if (sub / "calibration.json").is_file() else _runs_state(sub))
        except CosimError as e:
            rows.append(StudyState(sub.name, "unreadable", str(e).splitlines()[0][:200]))
    have = {r.name for r in rows}
    if have & set(REPRODUCED):
        rows += [StudyState(n, "not started", "no folder yet (`cosim reproduce` runs the studies in turn; rerun it "
                                              "to go on)") for n in REPRODUCED if n not in have]
    return rows
