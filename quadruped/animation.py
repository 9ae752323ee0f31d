"""The quadruped animated: a stick figure of the recorded motion, and its footfall diagram.

Researchers judge a gait by watching it. From a run's recorded motion (the body's 15 coordinates and
the four contact flags every few steps; the ``motion`` table, see quadruped.recorders.MotionRecorder)
this draws, frame by frame:

* the two bodies as boxes (front body, and the rear body turned by the waist angle θ_w about the
  waist axis, Eqs. A6, 8), the waist axis, and the four legs with hip, knee and tip (forelimbs red,
  hindlimbs blue, as the paper's Fig. 4), each foot filled while it is in contact (Eq. A8);
* the ground as a grid fixed in the world (it scrolls as the animal walks), seen from behind and
  to the right, the camera following the front body;
* beneath, the footfall diagram of the same window (a bar per limb while its foot is down) with a
  marker at the current time, and the time, the waist angle and the body's roll in a caption.

Positions come from the body model's own kinematics (body_exudyn.model.TreeData and
body_exudyn.kernels.frames, the functions the body's contact uses), so the figure is the model's
geometry, not a drawing of it. The video is WebM (VP9), its frames drawn by matplotlib with blitting
(the footfall diagram and everything else that does not move is drawn once; each frame redraws only
the moving artists, about ten times faster than a full redraw) and encoded by the ffmpeg of
imageio-ffmpeg (imageio_ffmpeg.write_frames; a PyPI wheel: nothing to install on the system), sampled at
``fps`` frames per simulated second: played at 1× it is real time, at ¼× a slow motion with every
frame still shown at a quarter of the rate. `html_player` embeds it with both speeds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .recorders import CONTACTS, MOTION_COORDINATES as COORDINATES  # noqa: E402  the recorded signals

COORDINATES, CONTACTS = list(COORDINATES), list(CONTACTS)
LIMB_COLORS = {1: "tab:red", 2: "tab:red", 3: "tab:blue", 4: "tab:blue"}   # Fig. 4
LIMB_LABELS = {1: "RF", 2: "LF", 3: "RH", 4: "LH"}
#: frames per simulated second: 50 (a frame every 20 ms, a twentieth of a stride) gives 12.5 frames per
#: second at a quarter of real time; the video's frame rate is the one the samples give, so 1x is real time
DEFAULT_FPS = 50
#: the default window: the run's last 2 s (about five strides of the paper's 0.4 s)
DEFAULT_WINDOW_S = 2.0
SLOW_MOTION = 0.25


class AnimationError(ValueError):
    """The run cannot be animated (no motion recorded, an empty window); the message says why."""


@dataclass
class Skeleton:
    """World positions (m) per frame: body outlines (n, 5, 3: closed), waist axis (n, 2, 3), and per limb
    hip, knee and tip (n, 4, 3)."""
    t: np.ndarray
    front: np.ndarray
    rear: np.ndarray
    waist: np.ndarray
    hip: np.ndarray
    knee: np.ndarray
    tip: np.ndarray
    contact: np.ndarray    # (n, 4) bool
    theta_w: np.ndarray    # rad
    roll: np.ndarray       # rad, the front body's roll (euler_1)


def skeleton(motion: pd.DataFrame, body_parameters: dict | None = None) -> Skeleton:
    """The stick figure of every row of ``motion`` (columns t, the body's coordinates, its contacts)
    for a body with ``body_parameters`` (the run's; defaults otherwise)."""
    from body_exudyn import kernels as K
    from body_exudyn.model import HIP_LINK, TIP_LINK, TreeData
    from body_exudyn.params import BodyParams
    missing = [c for c in ["t"] + COORDINATES + CONTACTS if c not in motion]
    if missing:
        raise AnimationError(f"the motion table lacks {', '.join(missing)}")
    fixed = {k: float(v) for k, v in (body_parameters or {}).items() if k in BodyParams.FIXED}
    p = BodyParams(**fixed)
    td = TreeData(p)
    q_all = motion[COORDINATES].to_numpy(np.float64)
    n = len(q_all)
    L, W = p.body_length, p.body_width
    front_local = np.array([[L / 2, -W / 2, 0], [L / 2, W / 2, 0], [-L / 2, W / 2, 0], [-L / 2, -W / 2, 0],
                            [L / 2, -W / 2, 0]])
    # the rear body's frame sits on the waist axis; its box spans the body length behind it
    rear_local = np.array([[0, -W / 2, -p.waist_z], [0, W / 2, -p.waist_z], [-L, W / 2, -p.waist_z],
                           [-L, -W / 2, -p.waist_z], [0, -W / 2, -p.waist_z]])
    out = {k: np.zeros((n, 5 if k in ("front", "rear") else (2 if k == "waist" else 4), 3))
           for k in ("front", "rear", "waist", "hip", "knee", "tip")}
    W_work = np.zeros(K.W_LEN)
    Rs, os_, axes = K.work_views(W_work)[:3]
    for k in range(n):
        K.frames(q_all[k], td.I, td.G, Rs, os_, axes)
        out["front"][k] = os_[5] + front_local @ Rs[5].T
        out["rear"][k] = os_[6] + rear_local @ Rs[6].T
        out["waist"][k] = os_[6] + np.array([[0.03, 0, 0], [-0.03, 0, 0]]) @ Rs[6].T
        for i in range(4):
            out["hip"][k, i] = os_[HIP_LINK[i]]
            out["knee"][k, i] = os_[TIP_LINK[i]]   # the lower link's origin is the knee
            out["tip"][k, i] = os_[TIP_LINK[i]] + Rs[TIP_LINK[i]] @ td.tip_local[i]
    return Skeleton(motion["t"].to_numpy(np.float64), out["front"], out["rear"], out["waist"], out["hip"],
                    out["knee"], out["tip"], motion[CONTACTS].to_numpy() != 0,
                    motion["theta_w"].to_numpy(np.float64), motion["euler_1"].to_numpy(np.float64))


def window(motion: pd.DataFrame, t_from: float | None, t_to: float | None, fps: float) -> pd.DataFrame:
    """The rows of ``motion`` in [t_from, t_to] (default: the last DEFAULT_WINDOW_S), thinned to
    ``fps`` frames per simulated second."""
    if not len(motion):
        raise AnimationError("no motion was recorded for this run (the study's [record] motion is off)")
    t = motion["t"].to_numpy()
    hi = t[-1] if t_to is None else float(t_to)
    lo = max(t[0], hi - DEFAULT_WINDOW_S) if t_from is None else float(t_from)
    if not hi > lo:
        raise AnimationError(f"the window {lo:g} s to {hi:g} s is empty")
    sel = motion[(t >= lo - 1e-9) & (t <= hi + 1e-9)]
    if len(sel) < 2:
        raise AnimationError(f"fewer than 2 recorded frames between {lo:g} s and {hi:g} s "
                             f"(the run lasted {t[0]:g} to {t[-1]:g} s)")
    dt = float(np.median(np.diff(sel["t"].to_numpy())))
    stride = max(1, int(round(1.0 / (fps * dt))))
    return sel.iloc[::stride].reset_index(drop=True)


def _project(points: np.ndarray, az: float, el: float) -> tuple[np.ndarray, np.ndarray]:
    """Orthographic view from azimuth ``az`` and elevation ``el`` (rad): screen x, y of world points."""
    ca, sa, ce, se = math.cos(az), math.sin(az), math.cos(el), math.sin(el)
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    return -sa * x + ca * y, -se * ca * x - se * sa * y + ce * z


def write_animation(motion: pd.DataFrame, path: Path, body_parameters: dict | None = None,
                    t_from: float | None = None, t_to: float | None = None, fps: float = DEFAULT_FPS,
                    title: str = "", dpi: int = 80) -> Path:
    """Render the stick figure and footfall diagram of ``motion`` into the WebM video ``path``."""
    import imageio_ffmpeg
    sel = window(motion, t_from, t_to, fps)
    sk = skeleton(sel, body_parameters)
    full = motion[(motion["t"] >= sel["t"].iloc[0] - 1e-9) & (motion["t"] <= sel["t"].iloc[-1] + 1e-9)]
    az, el = math.radians(-55.0), math.radians(18.0)
    fig = plt.figure(figsize=(6.4, 5.6), dpi=dpi)
    ax = fig.add_axes((0.02, 0.30, 0.96, 0.62))
    fax = fig.add_axes((0.10, 0.095, 0.86, 0.18))
    ax.set_aspect("equal")
    ax.set_axis_off()
    half = 0.20   # m of world shown around the front body
    # ground grid: lines every 5 cm, fixed in the world
    grid_lines = []
    for _ in range(18):
        grid_lines.append(ax.plot([], [], color="0.85", lw=0.8, zorder=0)[0])
    bodies = [ax.plot([], [], color=c, lw=2.2, zorder=3)[0] for c in ("0.15", "0.45")]
    waist = ax.plot([], [], color="tab:green", lw=2.5, zorder=4)[0]
    legs = {i: ax.plot([], [], color=LIMB_COLORS[i], lw=2.0, marker="o", ms=3, zorder=2 + (i in (1, 3)))[0]
            for i in (1, 2, 3, 4)}
    feet = {i: ax.plot([], [], marker="o", ms=7, color=LIMB_COLORS[i], mec=LIMB_COLORS[i], zorder=5)[0]
            for i in (1, 2, 3, 4)}
    shadow = ax.plot([], [], color="0.6", lw=1.0, ls=":", zorder=1)[0]
    caption = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=10.5, family="monospace")
    if title:
        fig.suptitle(title, fontsize=12, y=0.985)
    # the footfall diagram of the window, at full resolution, with a moving marker
    tf = full["t"].to_numpy()
    cf = full[CONTACTS].to_numpy() != 0
    for row, i in enumerate((1, 2, 3, 4)):
        on = cf[:, i - 1]
        edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
        spans = [(tf[a], tf[min(b, len(tf)) - 1] - tf[a]) for a, b in zip(edges[::2], edges[1::2])]
        fax.broken_barh(spans, (3 - row - 0.35, 0.7), color=LIMB_COLORS[i])
    fax.set_yticks([3, 2, 1, 0], [LIMB_LABELS[i] for i in (1, 2, 3, 4)])
    fax.set_xlim(tf[0], tf[-1])
    fax.set_ylim(-0.6, 3.6)
    fax.set_xlabel("t (s)", fontsize=9.5, labelpad=1)
    fax.tick_params(labelsize=8.5)
    for s in ("top", "right"):
        fax.spines[s].set_visible(False)
    marker = fax.axvline(tf[0], color="k", lw=1.2)

    def draw(k: int) -> None:
        cx, cy = sk.front[k, :4, 0].mean(), sk.front[k, :4, 1].mean()
        c = np.array([cx, cy, 0.0])
        g0 = math.floor((cx - 0.3) / 0.05) * 0.05
        j = 0
        for gx in np.arange(g0, cx + 0.3, 0.05)[:9]:
            sx, sy = _project(np.array([[gx, cy - 0.2, 0], [gx, cy + 0.2, 0]]) - c, az, el)
            grid_lines[j].set_data(sx, sy)
            j += 1
        for gy in np.arange(math.floor((cy - 0.2) / 0.05) * 0.05, cy + 0.2, 0.05)[:9]:
            sx, sy = _project(np.array([[cx - 0.3, gy, 0], [cx + 0.3, gy, 0]]) - c, az, el)
            grid_lines[j].set_data(sx, sy)
            j += 1
        for line in grid_lines[j:]:
            line.set_data([], [])
        for line, pts in zip(bodies, (sk.front[k], sk.rear[k])):
            line.set_data(*_project(pts - c, az, el))
        waist.set_data(*_project(sk.waist[k] - c, az, el))
        for i in (1, 2, 3, 4):
            chain = np.stack([sk.hip[k, i - 1], sk.knee[k, i - 1], sk.tip[k, i - 1]])
            legs[i].set_data(*_project(chain - c, az, el))
            fx, fy = _project(sk.tip[k, i - 1][None] - c, az, el)
            feet[i].set_data(fx, fy)
            feet[i].set_markerfacecolor(LIMB_COLORS[i] if sk.contact[k, i - 1] else "white")
        ground = np.stack([sk.front[k, :4].mean(axis=0), sk.rear[k, :4].mean(axis=0)]) * (1, 1, 0)
        shadow.set_data(*_project(ground - c, az, el))
        caption.set_text(f"t = {sk.t[k]:6.3f} s   θw = {math.degrees(sk.theta_w[k]):+5.1f}°   "
                         f"roll = {math.degrees(sk.roll[k]):+5.1f}°")
        marker.set_xdata([sk.t[k], sk.t[k]])

    ax.set_xlim(-half, half)
    ax.set_ylim(-0.06, 0.22)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # frames per second of video = frames per simulated second, from the samples themselves: 1x is real time
    rate = 1.0 / float(np.median(np.diff(sk.t)))
    moving = [*grid_lines, *bodies, waist, *legs.values(), *feet.values(), shadow, caption, marker]
    for a in moving:
        a.set_animated(True)   # left out of the full draw: the background is drawn once
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    width, height = canvas.get_width_height()
    tmp = path.with_name(path.stem + ".part.webm")
    frames = imageio_ffmpeg.write_frames(str(tmp), (width, height), pix_fmt_in="rgba", pix_fmt_out="yuv420p",
                                         fps=rate, quality=None, codec="libvpx-vp9", macro_block_size=16,
                                         output_params=["-b:v", "0", "-crf", "40", "-deadline", "realtime",
                                                        "-cpu-used", "8", "-row-mt", "1"])
    try:
        frames.send(None)
        for k in range(len(sk.t)):
            canvas.restore_region(background)
            draw(k)
            for a in moving:
                a.axes.draw_artist(a)
            frames.send(np.asarray(canvas.buffer_rgba()).tobytes())
        frames.close()
        tmp.replace(path)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return path


def html_player(src: str, caption: str, element_id: str) -> str:
    """A <figure> that plays the video ``src`` (relative to the page) in the page itself, looping, with
    buttons for real time and a quarter of it."""
    from html import escape
    vid = escape(element_id, quote=True)
    return (f"<figure class='animation'><video id='{vid}' src='{escape(src, quote=True)}' autoplay loop muted "
            f"playsinline controls preload='auto' style='max-width:100%;height:auto' width='512'></video>"
            f"<figcaption>{escape(caption)} <span class='speed'>speed: "
            f"<button type='button' onclick=\"document.getElementById('{vid}').playbackRate=1\">real time"
            f"</button> <button type='button' onclick=\"document.getElementById('{vid}').playbackRate="
            f"{SLOW_MOTION}\">slow motion ({SLOW_MOTION:g}×)</button></span></figcaption></figure>")
