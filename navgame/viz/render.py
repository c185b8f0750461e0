"""Recorded episodes and the figures made of them: snapshot grids (Figs. 3-5), animations, phi(t) (Fig. 7).

==================  =====================================================================================
function            what it does
==================  =====================================================================================
:func:`record`      run a scenario (B = 1) with its or a given adversary and record a :class:`Trajectory`
:func:`snapshot_grid`  2 x 4 panels at evenly spaced times, trails so far (as the paper's Figs. 3-5)
:func:`animate`     a GIF (Pillow) or, if ffmpeg is installed, an MP4
:func:`plot_phi`    phi at the robot against time (as Fig. 7)
==================  =====================================================================================

One world is drawn by :func:`navgame.viz.world.draw_world`. Command line: ``navgame render fig4 --out fig4.png
[--gif fig4.gif] [--phi fig4_phi.png] [--contours]``.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.game.rollout import rollout
from navgame.game.scenarios import Scenario
from navgame.game.scenarios import make as make_scenario
from navgame.policies import Adversary, make_adversary
from navgame.sim import OUTCOME_NAMES, BatchSim, SimParams
from navgame.viz.world import ROBOT_COLOR, Frame, agg_figure, draw_world

__all__ = ["Trajectory", "record", "snapshot_grid", "animate", "plot_phi"]

FloatArray = NDArray[np.float64]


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

    @property
    def steps(self) -> int:
        """Number of simulator steps recorded."""
        return int(self.t.shape[0] - 1)

    def frame(self, i: int) -> Frame:
        """Positions at record ``i``."""
        return Frame(
            self.robot[i], self.obstacles[i], self.target[i], float(self.t[i]), float(self.phi[i]),
            float(self.heading[i]),
        )  # fmt: skip

    def trails(self, i: int) -> dict[str, FloatArray]:
        """Paths from the start up to record ``i`` (inclusive), for :func:`draw_world`."""
        return {
            "robot": self.robot[: i + 1],
            "obstacles": self.obstacles[: i + 1],
            "target": self.target[: i + 1],
        }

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
        return (
            f"{self.scenario} seed {self.seed} (adversary {self.adversary}, speed ratio "
            f"{self.params.speed_ratio:g}): {what} at t = {self.t[-1]:.2f} after {self.steps} steps, "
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

    def on_step(sim: BatchSim) -> None:
        s = sim.state
        frames.append((float(s.t[0]), s.robot[0].copy(), s.obstacles[0].copy(), s.target[0].copy(),
                       float(s.phi[0]), float(s.heading[0])))  # fmt: skip

    ep = rollout(sc, None, adv, [int(seed)], on_step=on_step, max_steps=limit)
    return Trajectory(
        scenario=sc.name, params=p, adversary=str(spec), seed=int(seed),
        t=np.array([f[0] for f in frames]), robot=np.array([f[1] for f in frames]),
        obstacles=np.array([f[2] for f in frames]), target=np.array([f[3] for f in frames]),
        phi=np.array([f[4] for f in frames]), heading=np.array([f[5] for f in frames]),
        outcome=OUTCOME_NAMES[int(ep.outcome[0])], collided_with=int(ep.collided_with[0]),
        min_clearance=float(ep.min_clearance[0]),
    )  # fmt: skip


# ---------------------------------------------------------------------------------- figures to files


def snapshot_grid(
    traj: Trajectory,
    params: SimParams | None,
    path: str | Path,
    n: int = 8,
    *,
    ncols: int = 4,
    contours_k: float | None = None,
    panel_size: float = 3.0,
    dpi: float = 100,
) -> Path:
    """Panels at ``n`` evenly spaced times (first and last included) with the trails so far (Figs. 3-5).

    The image is ``ncols * panel_size * dpi`` by ``ceil(n / ncols) * panel_size * dpi`` pixels
    (1200 x 600 by default). ``params`` defaults to ``traj.params``. Returns the path written.
    """
    p = params if params is not None else traj.params
    if n < 1:
        raise ValueError(f"n (number of panels) must be >= 1, got {n}")
    ncols = min(ncols, n)
    nrows = math.ceil(n / ncols)
    fig = agg_figure((ncols * panel_size, nrows * panel_size), dpi)
    idx = np.unique(np.linspace(0, traj.steps, n).round().astype(int)) if traj.steps > 0 else np.array([0])
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for a, ax in enumerate(axes.ravel()):
        if a >= len(idx):
            ax.set_axis_off()
            continue
        i = int(idx[a])
        draw_world(ax, traj.frame(i), p, trails=traj.trails(i), contours_k=contours_k, legend=a == 0)
        ax.set_title(f"t = {traj.t[i]:.2f} s   phi = {traj.phi[i]:.3f}", fontsize=9)
    fig.suptitle(
        f"{traj.scenario}: adversary {traj.adversary}, speed ratio {p.speed_ratio:g}, seed {traj.seed}"
        f" -> {traj.outcome}",
        fontsize=10,
    )
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.90, wspace=0.05, hspace=0.15)
    out = Path(path)
    fig.savefig(out)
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
    dpi: float = 80,
) -> Path:
    """An animation of the episode: ``.gif`` (Pillow) or ``.mp4`` (needs ``ffmpeg`` on the PATH).

    At most ``max_frames`` frames (every ``stride``-th step); ``fps`` defaults to real time. The frames are
    ``size * dpi`` pixels square (320 x 320 by default). Returns the path written.
    """
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter

    p = params if params is not None else traj.params
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix == ".mp4":
        if shutil.which("ffmpeg") is None:
            raise ValueError(f"writing {out} needs ffmpeg, which is not installed; write a .gif instead")
    elif suffix != ".gif":
        raise ValueError(f"animation path must end in .gif or .mp4, got {out}")
    stride = max(1, math.ceil((traj.steps + 1) / max_frames))
    idx = list(range(0, traj.steps + 1, stride))
    if idx[-1] != traj.steps:
        idx.append(traj.steps)
    if fps is None:
        fps = min(30.0, max(1.0, 1.0 / (p.dt * stride)))
    fig = agg_figure((size, size), dpi)
    ax = fig.add_subplot(1, 1, 1)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.02, top=0.92)

    def update(i: int) -> list[Any]:
        ax.clear()
        draw_world(ax, traj.frame(i), p, trails=traj.trails(i), contours_k=contours_k)
        ax.set_title(f"{traj.scenario}  t = {traj.t[i]:.2f}  phi = {traj.phi[i]:.3f}", fontsize=9)
        return []

    anim = FuncAnimation(fig, update, frames=idx, blit=False, repeat=False)
    ifps = max(1, round(fps))
    writer = FFMpegWriter(fps=ifps) if suffix == ".mp4" else PillowWriter(fps=ifps)
    anim.save(str(out), writer=writer, dpi=dpi)
    return out


def plot_phi(traj: Trajectory, path: str | Path, *, log: bool = False, dpi: float = 100) -> Path:
    """phi at the robot against time (as the paper's Fig. 7); 600 x 350 pixels. Returns the path written."""
    fig = agg_figure((6.0, 3.5), dpi)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(traj.t, traj.phi, color=ROBOT_COLOR, linewidth=1.5)
    ax.set_xlabel("t")
    ax.set_ylabel("phi(x(t), t)")
    if log:
        ax.set_yscale("log")
    else:
        ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if traj.outcome != "running":
        ax.axvline(traj.t[-1], color="gray", linestyle=":", linewidth=1)
        ax.annotate(traj.outcome, (traj.t[-1], 0.95 if not log else float(np.nanmax(traj.phi))),
                    ha="right", va="top", fontsize=8, color="gray")  # fmt: skip
    ax.set_title(
        f"{traj.scenario}: phi at the robot (k = {traj.params.report_k:g}), seed {traj.seed}", fontsize=10
    )
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.15, top=0.89)
    out = Path(path)
    fig.savefig(out)
    return out
