"""The animation (quadruped.animation): its stick figure is the body model's own geometry, and the
video it writes plays at real time."""
from __future__ import annotations

import subprocess

import numpy as np
import pandas as pd
import pytest
import tomli_w

from quadruped import animation
from quadruped.recorders import MOTION_COORDINATES
from quadruped.runs import run_study
from quadruped.study import load_study


@pytest.fixture(scope="module")
def motion(tmp_path_factory):
    """1.5 s of the trot with the body's coordinates, contacts, tips and hips recorded every 2 ms."""
    d = tmp_path_factory.mktemp("anim")
    names = list(MOTION_COORDINATES) + [f"contact_{i}" for i in range(1, 5)] + \
        [f"tip_{i}_{c}" for i in range(1, 5) for c in "xyz"] + [f"hip_{i}_z" for i in range(1, 5)]
    study = {"study": {"name": "anim", "kind": "single", "duration_s": 1.5},
             "controller": {"parameters": {"ramp_time": 0.5}}, "initial": {"delta_13": 3.1},
             "record": {"every_steps": 20, "timeseries": [f"body.{n}" for n in names]}}
    (d / "s.toml").write_text(tomli_w.dumps(study))
    run_study(load_study(d / "s.toml"), d / "out", progress=False)
    ts = pd.read_parquet(d / "out" / "timeseries.parquet")
    ts.columns = [c.split(".", 1)[1] if c.startswith("body.") else c for c in ts.columns]
    return d, ts


def test_the_stick_figure_is_the_bodys_own_geometry(motion):
    _, ts = motion
    sk = animation.skeleton(ts)
    for i in range(1, 5):
        tips = ts[[f"tip_{i}_{c}" for c in "xyz"]].to_numpy()
        assert np.max(np.abs(sk.tip[:, i - 1] - tips)) < 1e-12
        assert np.max(np.abs(sk.hip[:, i - 1, 2] - ts[f"hip_{i}_z"].to_numpy())) < 1e-12
        # the knee lies a link length from hip and tip (Table I: 8 cm each)
        assert np.allclose(np.linalg.norm(sk.knee[:, i - 1] - sk.hip[:, i - 1], axis=1), 0.08)
        assert np.allclose(np.linalg.norm(sk.tip[:, i - 1] - sk.knee[:, i - 1], axis=1), 0.08)
    assert np.array_equal(sk.contact, ts[[f"contact_{i}" for i in range(1, 5)]].to_numpy() != 0)
    assert sk.contact.any() and not sk.contact.all()  # feet come and go in a trot
    # the rear body turns against the front by the waist angle about the body's axis
    front_axis = sk.front[:, 1] - sk.front[:, 0]
    rear_axis = sk.rear[:, 1] - sk.rear[:, 0]
    cosang = np.sum(front_axis * rear_axis, axis=1) / (np.linalg.norm(front_axis, axis=1) ** 2)
    assert np.allclose(np.arccos(np.clip(cosang, -1, 1)), np.abs(ts["theta_w"].to_numpy()), atol=1e-9)


def test_the_video_plays_at_real_time(motion):
    import imageio_ffmpeg
    d, ts = motion
    path = animation.write_animation(ts, d / "trot.webm", t_from=0.5, t_to=1.5, title="trot")
    assert path.stat().st_size > 10_000
    out = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path), "-f", "null", "-"],
                         capture_output=True, text=True)
    assert "vp9" in out.stderr and "fps" in out.stderr, out.stderr[-2000:]
    frames = int(out.stderr.rsplit("frame=", 1)[1].split()[0])
    assert frames == 51  # 0.5 to 1.5 s, a frame every 20 ms, both ends included
    assert " 50 fps" in out.stderr  # 50 frames a second of video: 1x is real time


def test_an_empty_window_is_refused(motion):
    _, ts = motion
    with pytest.raises(animation.AnimationError, match="empty"):
        animation.window(ts, 1.0, 0.5, 50)
    with pytest.raises(animation.AnimationError, match="no motion"):
        animation.window(ts.iloc[:0], None, None, 50)


# ---- the animation in the reports (quadruped.clips) ---------------------------------------------

@pytest.fixture(scope="module")
def trot(tmp_path_factory):
    from report_data import quick_results
    return quick_results("trot", tmp_path_factory)


def test_a_single_runs_report_animates_its_last_two_seconds_once(trot, tmp_path):
    import re
    from quadruped import clips, study_data
    d = study_data.load(trot)
    clip = clips.study_clip(d)
    t_end = float(d.runs["sim_time_s"].iloc[0])
    assert clip.run_id == d.runs["run_id"].iloc[0] and (clip.t_from, clip.t_to) == (t_end - 2.0, t_end)
    assert clip.title == "trot" and "Δ13 3.0" in clip.caption
    path = clips.render(trot, clip, tmp_path)
    assert path == tmp_path / "animation" / "run_end.webm" and path.stat().st_size > 10_000
    # rendered once: the same run, window and renderer reuse the file; another window renders anew
    stamp = path.stat().st_mtime_ns
    assert clips.render(trot, clip, tmp_path).stat().st_mtime_ns == stamp
    from dataclasses import replace
    clips.render(trot, replace(clip, t_from=clip.t_to - 1.0), tmp_path)
    assert path.stat().st_mtime_ns != stamp
    html = clips.player(path, clip, "anim-x", "animation/run_end.webm")
    src = re.search(r"<video id='anim-x' src='([^']+)'", html).group(1)
    import base64
    assert base64.b64decode(src.split(",", 1)[1]) == path.read_bytes()      # embedded: the page needs nothing beside it
    assert "playbackRate=1" in html and "playbackRate=0.25" in html and "href='animation/run_end.webm'" in html


def test_motion_is_recorded_by_default_for_short_runs_only(tmp_path):
    def observers(duration, motion=None):
        study = {"study": {"name": "m", "kind": "single", "duration_s": duration}, "initial": {"delta_13": 3.1},
                 "record": {"timeseries": []} | ({} if motion is None else {"motion": motion})}
        (tmp_path / "m.toml").write_text(tomli_w.dumps(study))
        return [o.type for o in load_study(tmp_path / "m.toml").runs()[0].observers]
    rec = "quadruped.recorders:MotionRecorder"
    assert rec in observers(150.0) and rec not in observers(150.1)
    assert rec not in observers(10.0, motion=False) and rec in observers(200.0, motion=True)


def test_a_report_without_motion_says_why(tmp_path):
    from quadruped import clips, study_data
    from quadruped.report import write_report
    study = {"study": {"name": "nomotion", "kind": "single", "duration_s": 1.0},
             "controller": {"parameters": {"ramp_time": 0.5}}, "initial": {"delta_13": 3.1},
             "record": {"motion": False, "timeseries": []}}
    (tmp_path / "s.toml").write_text(tomli_w.dumps(study))
    run_study(load_study(tmp_path / "s.toml"), tmp_path / "out", progress=False, serial=True)
    assert clips.study_clip(study_data.load(tmp_path / "out")) is None
    html = write_report(tmp_path / "out").read_text()
    assert "<video" not in html and not (tmp_path / "out" / "animation").exists()
    assert "No animation: no run of this study recorded its motion ([record] motion; on by default for runs up " \
           "to 150 s)." in html


def test_the_reproduction_shows_each_gait_a_study_held(trot, tmp_path):
    from quadruped import clips
    from quadruped.reproduce import gaits_html
    found = clips.gait_clips([trot, tmp_path / "not_a_study"])
    assert set(found) == {"trot", "walk", "pace"}
    folder, clip = found["trot"]
    assert folder == trot and clip.title == "trot"
    assert found["walk"] is None and found["pace"] is None
    html = gaits_html(tmp_path, [trot])
    assert html.count("<video ") == 1 and (tmp_path / "animation" / "trot.webm").is_file()
    assert "No settled walk" in html and "No settled pace" in html
    assert html.index("Trot") < html.index("Walk") < html.index("Pace")      # side by side, in the paper's order
