"""A 3-D stick-model animation of the robot along a motion, as a GIF (matplotlib, Pillow writer).

Drawn per frame: the base triangle through the actuated joints, each leg's links 1-3 from the
origins of D-H frames 1..4 (the model's own joint positions: generated leg_frames), the platform
triangle through the Hooke centres, and the platform path traced so far (and a reference path, dashed).
"""
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rrrt_runtime._generated.layout import LEGS

from ..core.defaults import ANIMATION_FRAMES
from ..core.errors import InputError, UnreachableError
from ..core.files import atomic_write
from ..core.progress import Progress, resolve
from ..core.types import FloatArray, StrPath
from ..model.assembly import leg_function
from ..model.dynamics import DEFAULT_BRANCH
from ..model.kinematics import inverse_kinematics_batch, true_joints
from ..model.robot import Robot

if TYPE_CHECKING:  # matplotlib is imported on first drawing
    from matplotlib.artist import Artist


#: GIF frame delays are whole centiseconds, and viewers slow down delays under 20 ms: frames are
#: spaced by at least MIN_FRAME_S, by about FRAME_S when the samples allow.
MIN_FRAME_S, FRAME_S = 0.02, 0.04
#: Width x height of the animation, pixels.
SIZE_PX = (960, 800)


def frame_indices(n: int, max_frames: int = ANIMATION_FRAMES) -> NDArray[np.int_]:
    """At most max_frames sample indices, evenly spread, first and last included."""
    return np.unique(np.linspace(0, n - 1, min(n, max_frames)).round().astype(int))


def frame_timing(t: ArrayLike, max_frames: int = ANIMATION_FRAMES) -> tuple[NDArray[np.int_], NDArray[np.int_], float]:
    """The frames of a real-time GIF of samples at times t: (sample indices, delays in ms, speed factor).

    Frames are evenly spread, about FRAME_S apart (fewer if the samples or max_frames are fewer);
    each is shown until the next one's time, rounded to the GIF's centiseconds without drift, so the
    delays add up to the motion's duration (plus the last frame's). A motion too short for
    MIN_FRAME_S between two frames is slowed, by the returned factor (1: real time)."""
    t = np.asarray(t, dtype=float)
    span = float(t[-1] - t[0])
    n = max(2, min(len(t), max_frames, int(span / FRAME_S) + 1))
    frames = frame_indices(len(t), n)
    slow = max(1.0, MIN_FRAME_S * (len(frames) - 1) / span)  # t increases: span > 0
    shown = np.round(100 * slow * (t[frames] - t[0])).astype(int)  # centiseconds from the start
    step = np.diff(shown)
    delays = 10 * np.append(step, round(float(np.mean(step))))
    return frames, np.maximum(delays, 10 * round(100 * MIN_FRAME_S)), slow


def joint_positions(robot: Robot, P: FloatArray, branch: FloatArray = DEFAULT_BRANCH) -> FloatArray:
    """Origins of D-H frames 1..6 of every leg at the platform positions P (N, 3): (N, leg, frame, xyz)."""
    ik = inverse_kinematics_batch(robot, P, elbow=branch[0], wrist=branch[1])
    if not ik.ok.all():
        i = int(np.argmin(ik.ok))
        raise UnreachableError(f"the platform at p = {np.round(P[i], 9).tolist()} (sample {i + 1} of {len(P)}) is out "
                               "of reach; nothing to draw there")
    frames = leg_function("leg_frames").map(len(P))
    out = np.empty((len(P), 3, 6, 3))
    for k in range(LEGS):
        T = frames(true_joints(robot, ik.q)[:, k, :].T, robot.geometry.leg(k))
        out[:, k] = np.stack([np.asarray(Tj)[:3, 3::4].T for Tj in T], axis=1)
    return out


class StickAnimation:
    """The figure and its per-frame drawing; `draw(j)` sets frame j, `save(path)` writes the GIF."""

    def __init__(self, robot: Robot, t: ArrayLike, P: ArrayLike, reference: ArrayLike | None = None, title: str = "",
                 branch: FloatArray = DEFAULT_BRANCH, max_frames: int = ANIMATION_FRAMES) -> None:
        from .plots import pyplot

        plt = pyplot()
        self.t, self.P = np.asarray(t, dtype=float), np.asarray(P, dtype=float)
        self.frames, self.delays, self.slow = frame_timing(self.t, max_frames)
        self.joints = joint_positions(robot, self.P[self.frames], branch)
        self.fig = plt.figure(figsize=(SIZE_PX[0] / 100, SIZE_PX[1] / 100), dpi=100)
        ax = self.fig.add_axes((0.0, 0.04, 1.0, 0.9), projection="3d")  # a 3-D view pads itself
        corners = np.concatenate([self.joints.reshape(-1, 3), self.P])
        low, high = corners.min(axis=0), corners.max(axis=0)
        centre, half = (low + high) / 2, (high - low).max() / 2 * 1.05
        for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
            setter(c - half, c + half)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        self.heading = title + (" (real time)" if self.slow == 1.0 else f" (slowed ×{self.slow:.3g}: GIF frames last ≥ 20 ms)")
        self.title = ax.set_title(self.heading)
        if reference is not None:
            ax.plot(*np.asarray(reference, dtype=float).T, "--", color="0.6", lw=1, label="reference path")
        self.lines = {"base": ax.plot([], [], [], "-", color="0.3", lw=2, label="base")[0],
                      "platform": ax.plot([], [], [], "-", color="C3", lw=2, label="platform")[0],
                      "path": ax.plot([], [], [], "-", color="C4", lw=1, label="platform path")[0]}
        for k in range(LEGS):
            self.lines[f"leg{k + 1}"] = ax.plot([], [], [], "o-", color=f"C{k}", lw=2, ms=3,
                                                label=f"leg {k + 1}")[0]
        ax.legend(fontsize=9, loc="upper left")
        self.draw(0)

    def draw(self, j: int) -> list["Artist"]:
        """Set the lines to frame j (an index into `frames`); returns the artists."""
        J = self.joints[j]
        base = J[:, 0][[0, 1, 2, 0]]
        platform = J[:, 3][[0, 1, 2, 0]]
        self.lines["base"].set_data_3d(*base.T)
        self.lines["platform"].set_data_3d(*platform.T)
        self.lines["path"].set_data_3d(*self.P[:self.frames[j] + 1].T)
        for k in range(LEGS):
            self.lines[f"leg{k + 1}"].set_data_3d(*J[k, :4].T)  # joints 1..4: links 1, 2, 3
        self.title.set_text(f"{self.heading}  t = {self.t[self.frames[j]]:.3f} s")
        return list(self.lines.values()) + [self.title]

    def save(self, path: StrPath, progress: Progress | None = None) -> Path:
        """Write the GIF, in real time (delays: frame_timing), looping; its frames reported to
        `progress` (a core.progress.Progress, default its current())."""
        from PIL import Image

        from .plots import pyplot

        images = []
        try:
            with resolve(progress).start(f"animation {Path(path).name}", len(self.frames), "frame") as bar:
                for j in range(len(self.frames)):
                    self.draw(j)
                    self.fig.canvas.draw()
                    images.append(Image.fromarray(np.asarray(self.fig.canvas.buffer_rgba())[..., :3]).quantize(colors=255))
                    bar.update(1)
            with atomic_write(path, "wb") as fh:  # whole or not at all
                images[0].save(fh, format="GIF", save_all=True, append_images=images[1:],
                               duration=[int(d) for d in self.delays], loop=0)
        except OSError as exc:
            raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
        finally:
            pyplot().close(self.fig)
        return Path(path)


def animate(robot: Robot, t: ArrayLike, P: ArrayLike, path: StrPath, reference: ArrayLike | None = None,
            title: str = "", branch: FloatArray = DEFAULT_BRANCH, progress: Progress | None = None) -> Path:
    """Write the stick-model animation of the platform motion P (N, 3) at times t to `path` (.gif),
    its frames reported to `progress` (a core.progress.Progress, default its current())."""
    return StickAnimation(robot, t, P, reference, title, branch).save(path, progress=progress)
