"""Slow-motion playback of simulated R4 motions in meshcat, live or as one HTML file.

A 40 G move lasts 70 ms, so playback is slowed down (``slow_motion``: wall
seconds per simulated second, 20 by default) and tracking errors of a few
millimetres are magnified (``magnify``): each robot is drawn with its plate at
x_d + magnify·(x − x_d), beside a translucent ghost posed at the desired x_d.
Two motions (e.g. dual-space vs PID) play side by side, 0.9 m apart.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from r4pin.errors import InvalidInputError, R4Error
from r4pin.params import R4Params, atomic_write_text

from .scene import Motion, R4Scene, require_meshcat

__all__ = ["PlaybackOptions", "Playback", "build_playback", "export_html", "serve"]

#: The robot's base hangs this high above meshcat's floor grid [m].
BASE_HEIGHT = 0.8
#: With automatic magnification, the largest error is drawn this large [m].
AUTO_DRAWN_ERROR = 0.05
#: Distance between two robots shown side by side [m].
SIDE_BY_SIDE = 0.9
_COLORS = ((0.85, 0.2, 0.2), (0.2, 0.45, 0.95))


@dataclass(frozen=True)
class PlaybackOptions:
    """How a motion is shown.

    Attributes:
        slow_motion: wall-clock seconds per simulated second (≥ 1).
        magnify: error magnification (≥ 1): drawn plate at x_d + magnify·(x − x_d).
            None (default): the same factor for every robot shown, such that the
            largest drawn error is :data:`AUTO_DRAWN_ERROR` (between 1 and 50).
        frame_dt: simulated time between animation frames [s].
        loop: repeat forever (else play once).
        ghost: draw the desired configuration as a translucent ghost.
    """

    slow_motion: float = 20.0
    magnify: float | None = None  # None: automatic
    frame_dt: float = 1e-3
    loop: bool = True
    ghost: bool = True

    def __post_init__(self):
        for name, low in (("slow_motion", 1.0), ("magnify", 1.0)):
            v = getattr(self, name)
            if v is None and name == "magnify":
                continue
            if not (np.isfinite(v) and v >= low):
                raise InvalidInputError(f"{name} must be a finite number >= {low}, got {v!r}")
        if not (np.isfinite(self.frame_dt) and self.frame_dt > 0):
            raise InvalidInputError(f"frame_dt must be > 0 [s], got {self.frame_dt!r}")

    @property
    def fps(self) -> float:
        """Animation frames per wall-clock second."""
        return 1.0 / (self.frame_dt * self.slow_motion)


@dataclass
class Playback:
    """A scene with its animation, ready to be served or exported."""

    vis: object
    motions: list[Motion]
    options: PlaybackOptions
    readout: dict
    magnify: float

    @property
    def duration(self) -> float:
        """Wall-clock length of one play-through [s]."""
        return (len(self.motions[0].t) - 1) / self.options.fps


def _line(points: np.ndarray, color, width: float = 2.0):
    import meshcat.geometry as mg

    return mg.Line(mg.PointsGeometry(np.asarray(points, dtype=np.float32).T),
                   mg.LineBasicMaterial(color=_hex(color), linewidth=width))


def _hex(rgb) -> int:
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def build_playback(motions: list[Motion], params: R4Params | None = None, options: PlaybackOptions | None = None,
                   vis=None) -> Playback:
    """Draw one or two robots and record their motion as a meshcat animation.

    Args:
        motions: one or two :class:`Motion` (same sample instants for two).
        params: the robot drawn (the nominal one by default).
        options: :class:`PlaybackOptions`.
        vis: a ``meshcat.Visualizer``; a new one (with its own local server) if None.
    """
    meshcat = require_meshcat()
    import meshcat.animation as ma
    import meshcat.geometry as mg

    options = options or PlaybackOptions()
    params = params if params is not None else R4Params()
    if not 1 <= len(motions) <= 2:
        raise InvalidInputError(f"the viewer shows one or two motions, got {len(motions)}")
    motions = [m.resample(options.frame_dt) for m in motions]
    if len(motions) == 2 and (len(motions[0].t) != len(motions[1].t) or
                              np.abs(motions[0].t - motions[1].t).max() > 1e-9):
        raise InvalidInputError("two motions shown side by side must share their sample instants")
    largest = max(float(np.max(np.linalg.norm(m.error, axis=1))) for m in motions)
    magnify = options.magnify
    if magnify is None:
        magnify = float(np.clip(AUTO_DRAWN_ERROR / max(largest, 1e-12), 1.0, 50.0))
    vis = vis if vis is not None else meshcat.Visualizer()
    vis.delete()
    lift = np.array([0.0, 0.0, BASE_HEIGHT])
    offsets = [lift + np.array([0.0, SIDE_BY_SIDE * (k - (len(motions) - 1) / 2), 0.0]) for k in range(len(motions))]
    robots, ghosts, drawn_all = [], [], []
    for k, (motion, off) in enumerate(zip(motions, offsets, strict=True)):
        robots.append(R4Scene(vis, params, name=f"r4/robot{k}", offset=off))
        if options.ghost:
            ghosts.append(R4Scene(vis, params, name=f"r4/ghost{k}", offset=off, color=(0.3, 0.85, 0.35, 0.25)))
        drawn = np.array([_drawable(robots[k], xd, magnify * (xa - xd))
                          for xd, xa in zip(motion.x_desired, motion.x, strict=True)])
        drawn_all.append(drawn)
        vis[f"r4/paths{k}/desired"].set_object(_line(motion.x_desired + off, (0.1, 0.7, 0.2)))
        vis[f"r4/paths{k}/actual"].set_object(_line(drawn + off, _COLORS[k % 2]))
        # error gauge: a bar beside the robot whose length is the current |e| (1 cm of bar per mm)
        color = mg.MeshLambertMaterial(color=_hex(_COLORS[k % 2]))
        vis[f"r4/gauge{k}/bar"].set_object(mg.Box([1.0, 0.012, 0.012]), color)
        vis[f"r4/gauge{k}/scale"].set_object(mg.Box([0.05, 0.004, 0.004]), mg.MeshLambertMaterial(color=0x333333))
        gauge = np.eye(4)
        gauge[:3, 3] = off + np.array([-0.35, -0.3, -0.3])
        vis[f"r4/gauge{k}"].set_transform(gauge)
        tick = np.eye(4)
        tick[:3, 3] = [0.025, 0.0, -0.012]
        vis[f"r4/gauge{k}/scale"].set_transform(tick)  # 5 mm of error = the tick's 5 cm
    vis["/Axes"].set_property("visible", False)
    vis["/Cameras/default"].set_transform(_camera(len(motions)))
    far = 0.8 + 0.45 * (len(motions) - 1)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [far, 0.15, far])

    anim = ma.Animation(default_framerate=options.fps)
    n = len(motions[0].t)
    for f in range(n):
        with anim.at_frame(vis, f) as frame:
            for k, motion in enumerate(motions):
                e = motion.x[f] - motion.x_desired[f]
                for path, T in robots[k].transforms(drawn_all[k][f]).items():
                    frame[path].set_transform(T)
                if ghosts:
                    for path, T in ghosts[k].transforms(motion.x_desired[f]).items():
                        frame[path].set_transform(T)
                length = max(1e-4, 10.0 * np.linalg.norm(e))  # 1 cm of bar per mm of error
                bar = np.eye(4)
                bar[0, 0] = length
                bar[0, 3] = 0.5 * length
                frame[f"r4/gauge{k}/bar"].set_transform(bar)
    vis.set_animation(anim, play=True, repetitions=100_000 if options.loop else 1)
    readout = {
        "fps": options.fps,
        "slow_motion": options.slow_motion,
        "magnify": round(magnify, 2),
        "t": np.round(motions[0].t, 6).tolist(),
        "labels": [m.label for m in motions],
        "error_mm": [np.round(np.linalg.norm(m.error, axis=1) * 1e3, 4).tolist() for m in motions],
    }
    return Playback(vis, motions, options, readout, magnify)


def _drawable(robot: R4Scene, x_desired: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """x_d + delta, or as much of delta as stays reachable (the magnified pose must exist)."""
    for scale in (1.0, 0.5, 0.25, 0.0):
        x = x_desired + scale * delta
        try:
            robot.kinematics.assemble(x)
            return x
        except R4Error:
            continue
    return x_desired  # pragma: no cover - x_desired itself is always reachable


def _camera(n: int) -> np.ndarray:
    cam = np.eye(4)
    cam[:3, 3] = [0.0, 0.0, BASE_HEIGHT - 0.35]
    return cam


_OVERLAY = """
<div id="r4-readout" style="position:fixed;left:12px;bottom:12px;z-index:10;font:14px/1.4 monospace;
 background:rgba(255,255,255,0.85);padding:8px 12px;border-radius:6px;white-space:pre"></div>
<script>
(function () {
  const R4 = __DATA__;
  const box = document.getElementById("r4-readout");
  function update() {
    const a = (typeof viewer !== "undefined") ? viewer.animator : null;
    const k = a ? Math.min(R4.t.length - 1, Math.max(0, Math.round(a.time * R4.fps))) : 0;
    let text = "t = " + R4.t[k].toFixed(4) + " s   (slow motion x" + R4.slow_motion +
               ", errors drawn x" + R4.magnify + ")";
    for (let i = 0; i < R4.labels.length; i++) {
      text += "\\n" + (R4.labels[i] || ("robot " + i)) + ": |e| = " + R4.error_mm[i][k].toFixed(3) + " mm";
    }
    box.textContent = text;
    requestAnimationFrame(update);
  }
  update();
})();
</script>
"""


def export_html(playback: Playback, path: str | Path) -> Path:
    """Write the scene and its animation as one self-contained HTML file (atomically).

    The page plays with no Python running; an overlay shows the simulated time
    and each robot's current tracking error, read from the animation clock.
    """
    html = playback.vis.static_html()
    overlay = _OVERLAY.replace("__DATA__", json.dumps(playback.readout, separators=(",", ":")))
    if "</body>" not in html:
        raise R4Error("meshcat's static export has no </body>: cannot add the readout")
    html = html.replace("</body>", overlay + "</body>", 1)
    path = Path(path)
    atomic_write_text(path, html)
    return path


def serve(playback: Playback, seconds: float | None = None, out=print) -> None:
    """Keep the live scene up: print its URL and the playback settings, then wait.

    Never waits for a browser to connect (a machine without one just gets the
    URL). ``seconds``: how long to keep serving (None: until Ctrl+C).
    """
    o = playback.options
    out(f"meshcat scene: {playback.vis.url()}")
    loop = ", looping" if o.loop else ""
    out(f"playing {', '.join(m.label or 'motion' for m in playback.motions)}: slow motion x{o.slow_motion:g} "
        f"({playback.duration:.1f} s per play-through{loop}), errors drawn x{playback.magnify:.3g}, "
        f"desired configuration as a green ghost; error gauge: 1 cm of bar per mm")
    for label, err in zip(playback.readout["labels"], playback.readout["error_mm"], strict=True):
        out(f"  {label or 'motion'}: |e| max {max(err):.3f} mm, mean {np.mean(err):.3f} mm over the shown window")
    if seconds is None:
        out("serving until Ctrl+C")
    try:
        time.sleep(seconds if seconds is not None else 10**9)
    except KeyboardInterrupt:
        pass
