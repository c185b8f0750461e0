"""Recorded episodes and the figures made of them: snapshot grids (Figs. 3-5), animations, phi(t) (Fig. 7).

==================  =====================================================================================
function            what it does
==================  =====================================================================================
:func:`record`      run a scenario (B = 1) with its or a given adversary and record a :class:`Trajectory`
:func:`snapshot_grid`  2 x 4 panels at evenly spaced times, trails so far (as the paper's Figs. 3-5)
:func:`animate`     a GIF (Pillow) or, if ffmpeg is installed, an MP4 (640 x 640 px)
(phi(t)             :mod:`navgame.viz.phi`: phi at the robot against time, as Fig. 7)
==================  =====================================================================================

One world is drawn by :func:`navgame.viz.world.draw_world`; fonts, colours and saving (PNG + PDF) follow
:mod:`navgame.viz.style`. Command line: ``navgame render fig4 --out fig4.png [--gif fig4.gif]
[--phi fig4_phi.png] [--contours] [--track/--no-track] [--noise CM]``; ``navgame figures`` draws them all.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from numpy.typing import NDArray

from navgame.compat import moved
from navgame.game.rollout import rollout
from navgame.game.scenarios import Scenario
from navgame.game.scenarios import make as make_scenario
from navgame.policies import Adversary, make_adversary
from navgame.sim import OUTCOME_NAMES, BatchSim, SimParams
from navgame.viz import style
from navgame.viz.world import Frame, agg_figure, draw_world

__all__ = ["Trajectory", "record", "snapshot_grid", "animate", "rising_intervals"]

FloatArray = NDArray[np.float64]


def rising_intervals(
    t: FloatArray, values: FloatArray, min_duration: float = 0.5, join: float = 0.1
) -> list[float]:
    """Durations of the intervals during which ``values`` (at times ``t``) rise for at least ``min_duration``;
    rises separated by dips shorter than ``join`` count as one (the robot's *backtracks* when ``values`` is its
    distance to the target: :meth:`Trajectory.backtracks`)."""
    out: list[float] = []
    start: float | None = None
    last = -math.inf
    for i in np.flatnonzero(np.diff(values) > 0):
        if start is None or t[i] - last > join:
            if start is not None and last - start >= min_duration:
                out.append(last - start)
            start = float(t[i])
        last = float(t[i + 1])
    if start is not None and last - start >= min_duration:
        out.append(last - start)
    return out


@dataclass
class Trajectory:
    """A recorded episode: positions and phi at times ``t[0] = 0, ..., t[T]`` (``T`` steps).

    ``robot`` (T+1, n), ``obstacles`` (T+1, m, n), ``target`` (T+1, n), ``phi``, ``heading`` and ``t`` (T+1,);
    ``outcome`` is ``"capture"``, ``"collision"``, ``"timeout"`` or ``"running"`` (stopped by ``max_steps``).
    """

    scenario: str
    params: SimParams
    adversary: str
    seed: int
    t: FloatArray
    robot: FloatArray
    obstacles: FloatArray
    target: FloatArray
    phi: FloatArray
    heading: FloatArray
    outcome: str
    collided_with: int
    min_clearance: float
    capture_time: float = math.nan
    """The first capture's time (tracking mode, ``capture_ends=False``, goes on after it); NaN if none."""

    def first_capture(self) -> float | None:
        """The time of the first capture, None if there was none."""
        ct = self.capture_time
        return float(ct) if ct is not None and math.isfinite(ct) else None

    def outcome_text(self) -> str:
        """How the episode ended, for a title: ``capture at 12.3 s``, ``timeout``, ``tracking (...)``."""
        cap = self.first_capture()
        what = self.outcome if self.outcome != "running" else "still running"
        if cap is not None and not self.params.capture_ends:
            what = f"tracking (first capture at {cap:.1f} s)"
        elif self.outcome == "capture":
            what = f"capture at {self.t[-1]:.1f} s"
        return what

    @property
    def steps(self) -> int:
        """Number of simulator steps recorded."""
        return int(self.t.shape[0] - 1)

    def frame(self, i: int) -> Frame:
        """Positions at record ``i``."""
        return Frame(
            self.robot[i],
            self.obstacles[i],
            self.target[i],
            float(self.t[i]),
            float(self.phi[i]),
            float(self.heading[i]),
        )

    def trails(self, i: int) -> dict[str, FloatArray]:
        """Paths from the start up to record ``i`` (inclusive), for :func:`draw_world`."""
        return {
            "robot": self.robot[: i + 1],
            "obstacles": self.obstacles[: i + 1],
            "target": self.target[: i + 1],
        }

    def backtracks(self, min_duration: float = 0.5, until: float | None = None) -> list[float]:
        """Durations of the robot's backtracks up to ``until`` (default: the first capture, else the end):
        intervals of at least ``min_duration`` seconds during which its distance to the target's surface rises."""
        end = (
            until
            if until is not None
            else (self.capture_time if math.isfinite(self.capture_time) else self.t[-1])
        )
        keep = self.t <= end
        d = np.linalg.norm(self.robot[keep] - self.target[keep], axis=-1) - self.params.target_radius
        return rising_intervals(self.t[keep], d, min_duration)

    def describe(self) -> str:
        """One line: outcome, time, steps, minimum clearance."""
        what = self.outcome
        if self.outcome == "collision":
            what += (
                " with the boundary"
                if self.collided_with == 0
                else f" with obstacle {self.collided_with - 1}"
            )
        elif self.outcome == "running":
            what = "still running (stopped by --steps)"
        if math.isfinite(self.capture_time) and not self.params.capture_ends and self.outcome == "capture":
            what = f"first capture at t = {self.capture_time:.2f}, then tracking"
        when = "to" if "tracking" in what else "at"
        return (
            f"{self.scenario} seed {self.seed} (adversary {self.adversary}, speed ratio "
            f"{self.params.speed_ratio:g}): {what} {when} t = {self.t[-1]:.2f} after {self.steps} steps, "
            f"min clearance {self.min_clearance:.3g}"
        )


# ------------------------------------------------------------------------------------------ rollout


def record(
    scenario: str | Scenario,
    adversary: str | Adversary | None = None,
    seed: int = 0,
    max_steps: int | None = None,
    **overrides: Any,
) -> Trajectory:
    """Run one episode (B = 1) through :func:`navgame.game.rollout.rollout` and record every step.

    Parameters
    ----------
    scenario:
        A scenario name or :class:`navgame.game.scenarios.Scenario`; ``overrides`` go to
        :func:`navgame.game.scenarios.make` (``speed_ratio=2``, ``k=20``, ...).
    adversary:
        An adversary spec or object; ``None``: the scenario's own.
    seed:
        The episode seed (the start as ``scenario.sample_start([seed])``).
    max_steps:
        Stop after this many steps even if the episode is still running (the scenario's ``horizon`` still
        applies and is not changed: learned adversaries observe time as a fraction of it).

    ``capture_ends=False`` (an override like the others) records in tracking mode: the episode goes on after
    the first capture (``Trajectory.capture_time``) to the horizon.
    """
    if isinstance(scenario, Scenario):
        sc = scenario.with_overrides(**overrides) if overrides else scenario
    else:
        sc = make_scenario(scenario, **overrides)
    adv = make_adversary(adversary if adversary is not None else sc.adversary)
    spec = (
        adversary if isinstance(adversary, str) else (adv.spec() if adversary is not None else sc.adversary)
    )
    p = sc.params
    limit = p.horizon if max_steps is None else min(int(max_steps), p.horizon)
    if limit < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    frames: list[tuple[float, FloatArray, FloatArray, FloatArray, float, float]] = []
    first_capture = [math.nan]

    def on_step(sim: BatchSim) -> None:
        s = sim.state
        first_capture[0] = float(s.capture_time[0])
        frames.append(
            (
                float(s.t[0]),
                s.robot[0].copy(),
                s.obstacles[0].copy(),
                s.target[0].copy(),
                float(s.phi[0]),
                float(s.heading[0]),
            )
        )

    ep = rollout(sc, None, adv, [int(seed)], on_step=on_step, max_steps=limit)
    return Trajectory(
        scenario=sc.name,
        params=p,
        adversary=str(spec),
        seed=int(seed),
        t=np.array([f[0] for f in frames]),
        robot=np.array([f[1] for f in frames]),
        obstacles=np.array([f[2] for f in frames]),
        target=np.array([f[3] for f in frames]),
        phi=np.array([f[4] for f in frames]),
        heading=np.array([f[5] for f in frames]),
        outcome=OUTCOME_NAMES[int(ep.outcome[0])],
        collided_with=int(ep.collided_with[0]),
        min_clearance=float(ep.min_clearance[0]),
        capture_time=first_capture[0],
    )


# ---------------------------------------------------------------------------------- figures to files


def snapshot_grid(
    traj: Trajectory,
    params: SimParams | None,
    path: str | Path,
    n: int = 8,
    *,
    ncols: int = style.MAX_COLUMNS,
    contours_k: float | None = None,
    panel_size: float = style.FULL_WIDTH / style.MAX_COLUMNS,
    dpi: float = style.DPI,
) -> Path:
    """Panels (a), (b), ... at ``n`` evenly spaced times (first and last included) with the trails so far, as
    the paper's Figs. 3-5; at most :data:`navgame.viz.style.MAX_COLUMNS` columns, the legend above the panels.

    Each panel is ``panel_size`` inches square (a 4-column grid is :data:`navgame.viz.style.FULL_WIDTH` wide),
    plus 0.62 inches for the title and legend; fonts are at least 8 pt at that size. ``params`` defaults to
    ``traj.params``. Writes the PNG ``path`` and a PDF beside it; returns the PNG's path.
    """

    p = params if params is not None else traj.params
    if n < 1:
        raise ValueError(f"n (number of panels) must be >= 1, got {n}")
    ncols = max(1, min(ncols, n, style.MAX_COLUMNS))
    nrows = math.ceil(n / ncols)
    head = 0.62
    width, height = ncols * panel_size, nrows * panel_size + head
    idx = np.unique(np.linspace(0, traj.steps, n).round().astype(int)) if traj.steps > 0 else np.array([0])
    with style.context():
        fig = agg_figure((width, height), dpi)
        axes = fig.subplots(nrows, ncols, squeeze=False)
        for a, ax in enumerate(axes.ravel()):
            if a >= len(idx):
                ax.set_axis_off()
                continue
            i = int(idx[a])
            r, c = divmod(a, ncols)
            last_row = r == nrows - 1 or a + ncols >= len(idx)
            draw_world(
                ax,
                traj.frame(i),
                p,
                trails=traj.trails(i),
                contours_k=contours_k,
                adversary=traj.adversary,
                labels=(last_row, c == 0),
            )
            label = f"({chr(97 + a)})" if a < 26 else f"({a + 1})"
            ax.set_title(
                f"{label} t = {traj.t[i]:.1f} s\n{style.phi_label(float(traj.phi[i]))}",
                fontsize=style.MIN_FONT_PT,
                pad=2,
                linespacing=1.1,
            )
        handles = [
            Line2D([], [], marker="o", ls="-", color=style.ROBOT_COLOR, ms=4, label="robot"),
            Patch(
                facecolor=style.color_of("adversary", traj.adversary),
                edgecolor=style.OBSTACLE_EDGE,
                alpha=0.6,
                label=f"obstacles ({traj.adversary.split(':')[0]})",
            ),
            Patch(facecolor=style.TARGET_COLOR, edgecolor="darkred", alpha=0.6, label="target"),
        ]
        title = (
            f"{traj.scenario}: adversary {traj.adversary}, speed ratio {p.speed_ratio:g}, seed {traj.seed}: "
            f"{traj.outcome_text()}"
        )
        fig.suptitle(style.wrap_title(title, width, 9.0), fontsize=9.0, y=1 - 0.05 / height, va="top")
        fig.legend(
            handles=handles,
            loc="upper center",
            ncol=3,
            bbox_to_anchor=(0.5, 1 - 0.3 / height),
            fontsize=style.MIN_FONT_PT,
            handlelength=1.2,
            columnspacing=1.2,
            borderaxespad=0.0,
        )
        fig.subplots_adjust(
            left=0.42 / width,
            right=1 - 0.06 / width,
            bottom=0.38 / height,
            top=1 - (head + 0.08) / height,
            wspace=0.08,
            hspace=0.42 * 1.75 / panel_size,
        )
        out = Path(path)
        style.save(fig, out)
    return out


def animate(
    traj: Trajectory,
    params: SimParams | None,
    path: str | Path,
    *,
    fps: float | None = None,
    max_frames: int = 120,
    contours_k: float | None = None,
    size: float = 4.0,
    dpi: float = 160,
) -> Path:
    """An animation of the episode: ``.gif`` (Pillow) or ``.mp4`` (needs ``ffmpeg`` on the PATH).

    At most ``max_frames`` frames (every ``stride``-th step); ``fps`` defaults to real time. The frames are
    ``size * dpi`` pixels square (640 x 640 by default; at least :data:`navgame.viz.style.MIN_ANIMATION_PX`).
    Returns the path written.
    """

    p = params if params is not None else traj.params
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix == ".mp4":
        if shutil.which("ffmpeg") is None:
            raise ValueError(f"writing {out} needs ffmpeg, which is not installed; write a .gif instead")
    elif suffix != ".gif":
        raise ValueError(f"animation path must end in .gif or .mp4, got {out}")
    if size * dpi < style.MIN_ANIMATION_PX:
        raise ValueError(
            f"animation frames must be at least {style.MIN_ANIMATION_PX} px wide, got size * dpi = {size * dpi:g}"
        )
    stride = max(1, math.ceil((traj.steps + 1) / max_frames))
    idx = list(range(0, traj.steps + 1, stride))
    if idx[-1] != traj.steps:
        idx.append(traj.steps)
    if fps is None:
        fps = min(30.0, max(1.0, 1.0 / (p.dt * stride)))
    with style.context():
        fig = agg_figure((size, size), dpi)
        ax = fig.add_axes((0.15, 0.2, 0.78, 0.7))
        handles = [
            Line2D([], [], marker="o", ls="-", color=style.ROBOT_COLOR, ms=4, label="robot"),
            Patch(facecolor=style.color_of("adversary", traj.adversary), alpha=0.6, label="obstacles"),
            Patch(facecolor=style.TARGET_COLOR, alpha=0.6, label="target"),
        ]
        fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=style.MIN_FONT_PT, frameon=False)

        def update(i: int) -> list[Any]:
            ax.clear()
            draw_world(
                ax, traj.frame(i), p, trails=traj.trails(i), contours_k=contours_k, adversary=traj.adversary
            )
            ax.set_title(
                f"{traj.scenario}  t = {traj.t[i]:.1f} s  {style.phi_label(float(traj.phi[i]))}", fontsize=9
            )
            return []

        anim = FuncAnimation(fig, update, frames=idx, blit=False, repeat=False)
        ifps = max(1, round(fps))
        writer = FFMpegWriter(fps=ifps) if suffix == ".mp4" else PillowWriter(fps=ifps)
        anim.save(str(out), writer=writer, dpi=dpi)
    return out


__getattr__ = moved(
    __name__,
    {
        "plot_phi": "navgame.viz.phi",
        "measured_phi": "navgame.viz.phi",
    },
)
"""Names that moved out of this module in 0.3 still import from here, with a DeprecationWarning."""
