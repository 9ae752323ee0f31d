"""Which stretch of which run a report animates, and the video of it beside the report.

A report shows the quadruped moving (quadruped.animation: the stick figure and its footfall diagram
with a marker at the current time):

* a study of free runs (single, grid): its first run's last DEFAULT_WINDOW_S, where the strides the
  settling rule judged end;
* a ramp (and a nested study's ramps): across its first walk/trot transition, from 2 s before the
  level change to 2 s after (the window of the report's footprint diagram, Fig. 5b), or without one
  the last 2 s of the first ramp;
* the reproduction (gait_clips): for each of the paper's gaits, the stretch of the reproduced studies
  that holds it best: the settled ramp level or free run in that gait with the smallest spread, its
  last 2 s.

A video is rendered once per run identity, window and renderer (the key file beside it): rewriting a
report does not render it again. The page embeds it as a ``data:`` URI, so that the report stays one
self-contained file that plays from a file, an e-mail or a copied folder with no server (a relative
``src`` would also play from file://, but breaks when report.html travels alone); the WebM file is
kept beside it for download.
"""
from __future__ import annotations

import base64
import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import pandas as pd

from cosim.results import ResultStore

from . import animation
from .paper import GAIT_DELTA_13, parameter_label

#: the folder beside report.html that holds the videos
FOLDER = "animation"
#: the window either side of a ramp's transition (s)
AROUND_TRANSITION_S = 2.0


@dataclass(frozen=True)
class Clip:
    """A stretch of one run to animate, and what to say under it."""
    name: str          # the video's file stem under animation/
    run_id: str
    t_from: float      # s
    t_to: float        # s
    caption: str
    title: str = ""    # drawn in the video itself


def has_motion(d) -> set[str]:
    """The runs of a study (quadruped.study_data.StudyData) that recorded their motion."""
    if not len(d.runs) or "parts" not in d.runs:
        return set()
    return {r for r, parts in zip(d.runs["run_id"], d.runs["parts"]) if "motion" in str(parts).split(",")}


def _last(d, rid: str, window: float = animation.DEFAULT_WINDOW_S) -> tuple[float, float]:
    t_end = float(d.runs.set_index("run_id").loc[rid, "sim_time_s"])
    return max(0.0, t_end - window), t_end


def study_clip(d) -> Clip | None:
    """The clip of a study's report (see the module's docstring), or None when it recorded no motion."""
    from .scorecard import band_transitions
    moving = has_motion(d)
    if not moving:
        return None
    if d.has_levels and len(d.levels):
        sweep = parameter_label(d.sweep).split(" (")[0] if d.sweep else "the parameter"
        up, dn = band_transitions(d.transitions)
        tr = pd.concat([up, dn]) if len(up) or len(dn) else d.transitions
        tr = tr[tr["run_id"].isin(moving)] if len(tr) else tr
        lv = d.levels
        if len(tr):
            r = tr.iloc[0]
            t_jump = float(lv[(lv["run_id"] == r["run_id"]) & (lv["value"] == r["from_value"])]["t_end"].iloc[0])
            t0, t1 = max(0.0, t_jump - AROUND_TRANSITION_S), t_jump + AROUND_TRANSITION_S
            return Clip("transition", r["run_id"], t0, t1,
                        f"Across the transition at {sweep} ≈ {r['at']:.3g} (Δ13 {r['delta_before']:.2f} → "
                        f"{r['delta_after']:.2f}, {r['gait_before']} → {r['gait_after']}), t = {t0:g}–{t1:g} s; the "
                        f"level changes at {t_jump:g} s", f"{r['gait_before']} → {r['gait_after']}")
        ramp = lv[~lv["settle"] & lv["run_id"].isin(moving)]
        if not len(ramp):
            return None
        rid = ramp["run_id"].iloc[0]    # the levels are in the study's order of runs: its first ramp
        last = ramp[ramp["run_id"] == rid].sort_values("level").iloc[-1]
        t1 = float(last["t_end"])
        t0 = max(0.0, t1 - animation.DEFAULT_WINDOW_S)
        return Clip("ramp_end", rid, t0, t1,
                    f"The {last['direction']} ramp's last level, {sweep} = {last['value']:g}: Δ13 {last['delta_13']:.2f} "
                    f"({last['gait']}), t = {t0:g}–{t1:g} s (no transition detected)", str(last["gait"]))
    free = d.free_runs()
    free = free[free["run_id"].isin(moving)] if len(free) else free
    if not len(free):
        return None
    rid = free["run_id"].iloc[0]
    t0, t1 = _last(d, rid)
    s = d.summary.set_index("run_id").loc[rid] if len(d.summary) and rid in set(d.summary["run_id"]) else None
    what = (f"{s['gait']}, Δ13 {s['delta_13']:.3f} rad" if s is not None and s["converged"] else
            f"not settled, Δ13 ≈ {s['delta_13']:.3f} rad" if s is not None and s["delta_13"] == s["delta_13"] else
            "not settled")
    n = f"run {rid[:8]}" if len(free) == 1 else f"run {rid[:8]} (the first of {len(free)})"
    return Clip("run_end", rid, t0, t1, f"{n}, its last {t1 - t0:g} s (t = {t0:g}–{t1:g} s): {what}",
                str(s["gait"]) if s is not None and s["converged"] else "")


def gait_clips(folders: list[Path]) -> dict[str, tuple[Path, Clip] | None]:
    """For each of the paper's gaits, the (folder, clip) of the studies in ``folders`` that holds it best
    (the settled ramp level or free run in that gait with the smallest spread, its last 2 s), or None."""
    from . import study_data
    best: dict[str, tuple[float, Path, Clip]] = {}
    for f in folders:
        try:
            d = study_data.load(f)
        except Exception:   # a folder that is not (yet) a study's has no clip
            continue
        moving = has_motion(d)
        cands = []
        if d.has_levels and len(d.levels):
            sweep = parameter_label(d.sweep).split(" (")[0] if d.sweep else "the parameter"
            lv = d.levels[~d.levels["settle"] & d.levels["settled"] & d.levels["run_id"].isin(moving)]
            for r in lv.itertuples():
                t1 = float(r.t_end)
                t0 = max(0.0, t1 - animation.DEFAULT_WINDOW_S)
                cands.append((r.gait, float(r.spread), Clip(
                    f"{r.gait}", r.run_id, t0, t1, f"{d.name}: the {r.direction} ramp at {sweep} = {r.value:g}, "
                    f"t = {t0:g}–{t1:g} s: Δ13 {r.delta_13:.2f} rad (spread {r.spread:.3f})", r.gait)))
        if len(d.summary):
            free = set(d.free_runs()["run_id"]) & moving
            for r in d.summary[d.summary["converged"] & d.summary["run_id"].isin(free)].itertuples():
                t0, t1 = _last(d, r.run_id)
                cands.append((r.gait, float(r.spread), Clip(
                    f"{r.gait}", r.run_id, t0, t1, f"{d.name}: run {r.run_id[:8]}, t = {t0:g}–{t1:g} s: Δ13 "
                    f"{r.delta_13:.2f} rad (spread {r.spread:.3f})", r.gait)))
        for gait, spread, clip in cands:
            if gait in GAIT_DELTA_13 and (gait not in best or spread < best[gait][0]):
                best[gait] = (spread, f, clip)
    return {g: (best[g][1], best[g][2]) if g in best else None for g in GAIT_DELTA_13}


def _key(run_id: str, clip: Clip, body: dict) -> str:
    """What determines the video: the run (its identity determines its motion), the window, the title,
    the body's geometry and the renderer's code."""
    code = hashlib.sha256(Path(animation.__file__).read_bytes()).hexdigest()
    return hashlib.sha256(json.dumps([run_id, clip.t_from, clip.t_to, clip.title, body, animation.DEFAULT_FPS,
                                      code], sort_keys=True, default=str).encode()).hexdigest()


def body_parameters(manifest: dict, run_id: str) -> dict:
    """The body unit's parameters of a run, from the manifest (its geometry shapes the stick figure)."""
    for r in manifest.get("runs", []):
        if r.get("run_id") == run_id:
            for u in r.get("config", {}).get("units", []):
                if u.get("name") == "body":
                    return dict(u.get("parameters", {}))
    return {}


def render(out_dir: Path, clip: Clip, folder: Path) -> Path:
    """``folder``/animation/CLIP.webm of the clip's run in ``out_dir``, rendered unless a video of the same
    key (_key) is already there."""
    out_dir, folder = Path(out_dir), Path(folder)
    store = ResultStore(out_dir)
    body = body_parameters(store.manifest(), clip.run_id)
    path = folder / FOLDER / f"{clip.name}.webm"
    keyfile = path.with_suffix(".json")
    key = _key(clip.run_id, clip, body)
    if path.is_file() and keyfile.is_file():
        try:
            if json.loads(keyfile.read_text()).get("key") == key:
                return path
        except ValueError:
            pass
    motion = store.read("motion", [clip.run_id])
    if not len(motion):
        raise animation.AnimationError(f"run {clip.run_id} of {out_dir} recorded no motion ([record] motion)")
    motion = motion.drop(columns=["run_id"])
    animation.write_animation(motion, path, body, clip.t_from, clip.t_to, title=clip.title)
    keyfile.write_text(json.dumps({"key": key, "clip": asdict(clip), "study": str(out_dir)}, indent=1))
    return path


def data_uri(path: Path) -> str:
    """The video as a data: URI (the page that embeds it needs nothing beside it)."""
    return "data:video/webm;base64," + base64.b64encode(Path(path).read_bytes()).decode()


def player(path: Path, clip: Clip, element_id: str, href: str) -> str:
    """The clip's player (animation.html_player: real time and slow motion), the video embedded, with a
    link to the file beside the page (``href``, relative to it)."""
    cap = (f"{clip.caption}. Beneath the figure, the footfall diagram of the same stretch (bars: feet on the "
           f"ground; the line: now). Feet filled while in contact; forelimbs red, hindlimbs blue; the green bar "
           f"is the waist axis.")
    html = animation.html_player(data_uri(path), cap, element_id)
    from html import escape
    return html.replace("</figcaption>", f" File: <a href='{escape(href, quote=True)}'>WebM</a></figcaption>", 1)
