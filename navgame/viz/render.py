"""Drawing with matplotlib: the world, trails, phi contours, snapshot grids (Figs. 3-5), phi(t) (Fig. 7).

Files are drawn on Agg figures (:class:`matplotlib.figure.Figure`, no pyplot, no global backend change), so
this module works headless and inside other programs' matplotlib sessions. Only the environment's ``"human"``
render mode opens a pyplot window.

==================  =====================================================================================
function            what it does
==================  =====================================================================================
:func:`draw_world`  one frame on an axes: workspace circle, obstacles, target sphere, robot, trails, optional
                    phi contours (3-D worlds: the x-y projection, contours on the robot's z plane)
:func:`record`      run a scenario (B = 1) with its or a given adversary and record a :class:`Trajectory`
:func:`snapshot_grid`  2 x 4 panels at evenly spaced times, trails so far (as the paper's Figs. 3-5)
:func:`animate`     a GIF (Pillow) or, if ffmpeg is installed, an MP4
:func:`plot_phi`    phi at the robot against time (as Fig. 7)
==================  =====================================================================================

Command line: ``navgame render fig4 --out fig4.png [--gif fig4.gif] [--phi fig4_phi.png] [--contours]``.
"""

from __future__ import annotations

import argparse
import math
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from navgame.core.navfn import evaluate
from navgame.core.world import SphereWorld
from navgame.game.rollout import rollout
from navgame.game.scenarios import Scenario
from navgame.game.scenarios import make as make_scenario
from navgame.policies import Adversary, make_adversary
from navgame.sim import OUTCOME_NAMES, BatchSim, SimParams

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


__all__ = [
    "Frame",
    "Trajectory",
    "draw_world",
    "record",
    "snapshot_grid",
    "animate",
    "plot_phi",
    "add_arguments",
    "run",
]

FloatArray = NDArray[np.float64]
ArrayLikeF = Any  # arrays or nested sequences of floats

ROBOT_COLOR = "tab:blue"
OBSTACLE_COLOR = "tab:red"
TARGET_COLOR = "tab:green"


@dataclass
class Frame:
    """One world's positions at one time (world units): robot (n,), obstacles (m, n), target (n,)."""

    robot: FloatArray
    obstacles: FloatArray
    target: FloatArray
    t: float = 0.0
    phi: float = math.nan
    heading: float = math.nan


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


# ------------------------------------------------------------------------------------------- drawing


def _as_frame(state: Any, b: int = 0) -> Frame:
    """A :class:`Frame` from a Frame, a :class:`navgame.sim.batch.SimState` (world ``b``) or a mapping of arrays."""
    if isinstance(state, Frame):
        return state
    if isinstance(state, Mapping):
        get = state.__getitem__
        opt = state.get
    else:
        get = lambda k: getattr(state, k)  # noqa: E731
        opt = lambda k, d=None: getattr(state, k, d)  # noqa: E731
    robot = np.asarray(get("robot"), np.float64)
    obst = np.asarray(get("obstacles"), np.float64)
    target = np.asarray(get("target"), np.float64)
    t, phi, heading = opt("t", 0.0), opt("phi", math.nan), opt("heading", math.nan)
    if robot.ndim == 2:  # batch-first state: pick world b
        robot, obst, target = robot[b], obst[b], target[b]
        t = np.asarray(t).reshape(-1)[b] if t is not None else 0.0
        phi = np.asarray(phi).reshape(-1)[b] if phi is not None else math.nan
        heading = np.asarray(heading).reshape(-1)[b] if heading is not None else math.nan
    return Frame(robot, obst, target, float(t), float(phi), float(heading))


def phi_grid(
    frame: Frame, params: SimParams, k: float, resolution: int = 120
) -> tuple[FloatArray, FloatArray, np.ma.MaskedArray]:
    """phi on a grid over the workspace (the x-y plane through the robot for n = 3), NaN masked.

    Evaluated, as the simulator does, on the world scaled to ``rho0 = 1``.
    """

    r0 = params.rho0
    g = np.linspace(-r0, r0, resolution)
    X, Y = np.meshgrid(g, g)
    pts = np.zeros((resolution * resolution, params.n))
    pts[:, 0], pts[:, 1] = X.ravel(), Y.ravel()
    if params.n == 3:
        pts[:, 2] = frame.robot[2]
    world = SphereWorld(
        1.0, frame.obstacles / r0, np.asarray(params.obstacle_radii) / r0, frame.target / r0,
        params.target_radius / r0, validate=False,
    )  # fmt: skip
    with np.errstate(all="ignore"):
        phi = evaluate(world, pts / r0, float(k)).phi.reshape(resolution, resolution)
    return X, Y, np.ma.masked_invalid(phi)


def draw_world(
    ax: Axes,
    state: Any,
    params: SimParams,
    trails: Mapping[str, ArrayLikeF] | None = None,
    contours_k: float | None = None,
    *,
    b: int = 0,
    legend: bool = False,
) -> Axes:
    """Draw one frame on ``ax``.

    Parameters
    ----------
    ax:
        A matplotlib axes (cleared by the caller if reused).
    state:
        A :class:`Frame`, a :class:`navgame.sim.batch.SimState` (world ``b`` of the batch is drawn) or a mapping
        with ``robot`` (n,), ``obstacles`` (m, n), ``target`` (n,) and optionally ``heading``.
    params:
        The simulator parameters (radii, ``rho0``, kinematics).
    trails:
        Paths so far: a mapping with ``robot`` (T, n), ``obstacles`` (T, m, n), ``target`` (T, n); any may be
        missing (e.g. :meth:`Trajectory.trails`).
    contours_k:
        Draw filled phi contours at this k (``None``: none).
    legend:
        Add a legend (robot, obstacles, target).
    """
    from matplotlib.patches import Circle

    f = _as_frame(state, b)
    r0 = params.rho0
    if contours_k is not None:
        X, Y, Z = phi_grid(f, params, contours_k)
        ax.contourf(X, Y, Z, levels=np.linspace(0.0, 1.0, 11), cmap="viridis", alpha=0.45, zorder=0)
        ax.contour(
            X, Y, Z, levels=np.linspace(0.1, 0.9, 9), colors="k", linewidths=0.3, alpha=0.5, zorder=0.5
        )
    ax.add_patch(Circle((0.0, 0.0), r0, fill=False, edgecolor="black", linewidth=1.5, zorder=1))
    if trails is not None:
        tr = trails.get("robot")
        if tr is not None and len(tr) > 1:
            tr = np.asarray(tr)
            ax.plot(tr[:, 0], tr[:, 1], color=ROBOT_COLOR, linewidth=1.2, zorder=2)
        to = trails.get("obstacles")
        if to is not None and len(to) > 1:
            to = np.asarray(to)
            for j in range(to.shape[1]):
                ax.plot(
                    to[:, j, 0], to[:, j, 1], color=OBSTACLE_COLOR, linewidth=0.8, linestyle="--", zorder=2
                )
        tt = trails.get("target")
        if tt is not None and len(tt) > 1:
            tt = np.asarray(tt)
            ax.plot(tt[:, 0], tt[:, 1], color=TARGET_COLOR, linewidth=0.8, linestyle=":", zorder=2)
    for j, rj in enumerate(params.obstacle_radii):
        o = f.obstacles[j]
        ax.add_patch(
            Circle(
                (o[0], o[1]), rj, facecolor=OBSTACLE_COLOR, edgecolor="darkred", alpha=0.55, zorder=3,
                label="obstacles" if j == 0 else None,
            )
        )  # fmt: skip
        ax.annotate(str(j), (o[0], o[1]), ha="center", va="center", fontsize=7, color="white", zorder=4)
    ax.add_patch(
        Circle(
            (f.target[0], f.target[1]), params.target_radius, facecolor=TARGET_COLOR, edgecolor="darkgreen",
            alpha=0.6, zorder=3, label="target",
        )
    )  # fmt: skip
    ax.plot([f.robot[0]], [f.robot[1]], "o", color=ROBOT_COLOR, markersize=6, zorder=5, label="robot")
    if params.kinematics == "unicycle" and math.isfinite(f.heading):
        L = 0.08 * r0
        ax.annotate(
            "", xy=(f.robot[0] + L * math.cos(f.heading), f.robot[1] + L * math.sin(f.heading)),
            xytext=(f.robot[0], f.robot[1]), arrowprops={"arrowstyle": "->", "color": ROBOT_COLOR}, zorder=5,
        )  # fmt: skip
    lim = 1.05 * r0
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if params.n == 3:
        ax.set_xlabel("x-y projection", fontsize=7)
    if legend:
        ax.legend(
            loc="upper right", bbox_to_anchor=(1.0, 1.0), borderaxespad=0.1, fontsize=6, framealpha=0.8,
            handlelength=1.0, borderpad=0.3, labelspacing=0.2,
        )  # fmt: skip
    return ax


# ----------------------------------------------------------------------------------- figure helpers


def _agg_figure(figsize: tuple[float, float], dpi: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def new_figure(human: bool = False, size: float = 5.0, dpi: float = 80) -> tuple[Any, Axes, bool]:
    """A square figure with one axes: an Agg figure, or a pyplot window for ``human``."""
    if human:
        import matplotlib.pyplot as plt

        plt.ion()
        fig, ax = plt.subplots(figsize=(size, size), dpi=dpi)
        return fig, ax, True
    fig = _agg_figure((size, size), dpi)
    return fig, fig.add_subplot(1, 1, 1), False


def figure_to_rgb(fig: Figure) -> NDArray[np.uint8]:
    """The figure as an (H, W, 3) uint8 array."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]


def show_human(fig: Any, pause: float) -> None:
    """Show/refresh a pyplot window and process its events for ``pause`` seconds."""
    import matplotlib.pyplot as plt

    fig.canvas.draw_idle()
    plt.pause(pause)


def close_figure(fig: Any, human: bool) -> None:
    """Close a figure made by :func:`new_figure`."""
    if human:
        import matplotlib.pyplot as plt

        plt.close(fig)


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
    fig = _agg_figure((ncols * panel_size, nrows * panel_size), dpi)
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
    fig = _agg_figure((size, size), dpi)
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
    fig = _agg_figure((6.0, 3.5), dpi)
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


# ---------------------------------------------------------------------------------------------- CLI


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame render``."""
    parser.add_argument("scenario", help="scenario name (`navgame scenarios` lists them)")
    parser.add_argument("--out", default=None, help="snapshot grid PNG (default: SCENARIO.png)")
    parser.add_argument("--gif", default=None, help="also write an animation (.gif, or .mp4 with ffmpeg)")
    parser.add_argument("--phi", default=None, help="phi(t) plot (default: <out stem>_phi.png)")
    parser.add_argument("--no-phi", action="store_true", help="do not write the phi(t) plot")
    parser.add_argument(
        "--adversary", default=None, help="adversary spec, e.g. 'swarm:nu1=3' (default: the scenario's)"
    )
    parser.add_argument("--speed-ratio", type=float, default=None, help="v_robot_max / v_obstacle_max")
    parser.add_argument("--k", type=float, default=None, help="the navigation function's k")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    parser.add_argument("--steps", type=int, default=None, help="stop after this many steps")
    parser.add_argument("--panels", type=int, default=8, help="number of snapshot panels (default 8)")
    parser.add_argument(
        "--contours", nargs="?", type=float, const=0.0, default=None, metavar="K",
        help="draw phi contours (at k = K; without K at the scenario's report_k)",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """``navgame render``: roll out, write the grid (and phi(t), the animation), print paths and outcome."""

    overrides: dict[str, Any] = {}
    if args.speed_ratio is not None:
        overrides["speed_ratio"] = args.speed_ratio
    if args.k is not None:
        overrides["k"] = args.k
    sc = make_scenario(args.scenario, **overrides)
    if args.steps is not None and args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    out = Path(args.out) if args.out else Path(f"{sc.name}.png")
    if out.suffix.lower() != ".png":
        raise ValueError(f"--out must be a .png file, got {out}")
    ck: float | None = None
    if args.contours is not None:
        ck = sc.params.report_k if args.contours == 0.0 else float(args.contours)
    traj = record(sc, adversary=args.adversary, seed=args.seed, max_steps=args.steps)
    written = [snapshot_grid(traj, sc.params, out, n=args.panels, contours_k=ck)]
    if not args.no_phi:
        written.append(plot_phi(traj, Path(args.phi) if args.phi else out.with_name(f"{out.stem}_phi.png")))
    if args.gif:
        written.append(animate(traj, sc.params, args.gif, contours_k=ck))
    for w in written:
        print(f"wrote {w}")
    print(traj.describe())
    return 0
