"""Drawing one world with matplotlib: workspace, obstacles, target sphere, robot, trails and phi contours.

Figures are Agg figures (:class:`matplotlib.figure.Figure`, no pyplot, no global backend change), so this
works headless and inside other programs' matplotlib sessions; only the environments' ``"human"`` render mode
opens a pyplot window (:func:`new_figure` with ``human=True``). Colours, fonts and axis labels follow
:mod:`navgame.viz.style` (target red, robot blue, obstacles in their adversary's colour).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib.backends import BackendFilter, backend_registry
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from numpy.typing import NDArray

from navgame.core.navfn import evaluate
from navgame.core.world import SphereWorld
from navgame.sim import SimParams
from navgame.viz import style

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "Frame",
    "frame_of",
    "phi_grid",
    "draw_world",
    "new_figure",
    "figure_to_rgb",
    "show_human",
    "close_figure",
    "agg_figure",
    "display_available",
    "ROBOT_COLOR",
    "OBSTACLE_COLOR",
    "TARGET_COLOR",
]

FloatArray = NDArray[np.float64]
ArrayLikeF = Any  # arrays or nested sequences of floats

ROBOT_COLOR = style.ROBOT_COLOR
OBSTACLE_COLOR = "0.55"
"""Obstacles of no named adversary (otherwise ``style.color_of("adversary", spec)``)."""
TARGET_COLOR = style.TARGET_COLOR


@dataclass
class Frame:
    """One world's positions at one time (world units): robot (n,), obstacles (m, n), target (n,)."""

    robot: FloatArray
    obstacles: FloatArray
    target: FloatArray
    t: float = 0.0
    phi: float = math.nan
    heading: float = math.nan


# ------------------------------------------------------------------------------------------- drawing


def frame_of(state: Any, b: int = 0) -> Frame:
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
        1.0,
        frame.obstacles / r0,
        np.asarray(params.obstacle_radii) / r0,
        frame.target / r0,
        params.target_radius / r0,
        validate=False,
    )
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
    adversary: str | None = None,
    labels: tuple[bool, bool] = (True, True),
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
        Add a legend (robot, obstacles, target) outside the data, right of the axes (grids use a figure
        legend instead: the artists carry labels).
    adversary:
        The adversary's spec: the obstacles are drawn in its colour (:func:`navgame.viz.style.color_of`).
    labels:
        Whether to write the x and the y axis label (``x [cm]`` in the lab, ``x / rho0`` otherwise) and tick
        labels; grids label only their outer panels.
    """
    f = frame_of(state, b)
    r0 = params.rho0
    if contours_k is not None:
        X, Y, Z = phi_grid(f, params, contours_k)
        ax.contourf(X, Y, Z, levels=np.linspace(0.0, 1.0, 11), cmap="Greys", alpha=0.35, zorder=0)
        ax.contour(
            X, Y, Z, levels=np.linspace(0.1, 0.9, 9), colors="k", linewidths=0.3, alpha=0.5, zorder=0.5
        )
    ocol = style.color_of("adversary", adversary) if adversary else OBSTACLE_COLOR
    ax.add_patch(Circle((0.0, 0.0), r0, fill=False, edgecolor=style.WORKSPACE_COLOR, linewidth=1.2, zorder=1))
    if trails is not None:
        tr = trails.get("robot")
        if tr is not None and len(tr) > 1:
            tr = np.asarray(tr)
            ax.plot(tr[:, 0], tr[:, 1], color=ROBOT_COLOR, linewidth=1.2, zorder=2)
        to = trails.get("obstacles")
        if to is not None and len(to) > 1:
            to = np.asarray(to)
            for j in range(to.shape[1]):
                ax.plot(to[:, j, 0], to[:, j, 1], color=ocol, linewidth=0.8, linestyle="--", zorder=2)
        tt = trails.get("target")
        if tt is not None and len(tt) > 1:
            tt = np.asarray(tt)
            ax.plot(tt[:, 0], tt[:, 1], color=TARGET_COLOR, linewidth=0.8, linestyle=":", zorder=2)
    for j, rj in enumerate(params.obstacle_radii):
        o = f.obstacles[j]
        ax.add_patch(
            Circle(
                (o[0], o[1]),
                rj,
                facecolor=ocol,
                edgecolor=style.OBSTACLE_EDGE,
                alpha=0.6,
                linewidth=0.6,
                zorder=3,
                label=(f"obstacles ({adversary.split(':')[0]})" if adversary else "obstacles")
                if j == 0
                else None,
            )
        )
        ax.annotate(
            str(j),
            (o[0], o[1]),
            ha="center",
            va="center",
            fontsize=style.MIN_FONT_PT,
            color="white",
            zorder=4,
        )
    ax.add_patch(
        Circle(
            (f.target[0], f.target[1]),
            params.target_radius,
            facecolor=TARGET_COLOR,
            edgecolor="darkred",
            alpha=0.6,
            linewidth=0.6,
            zorder=3,
            label="target",
        )
    )
    ax.plot([f.robot[0]], [f.robot[1]], "o", color=ROBOT_COLOR, markersize=5, zorder=5, label="robot")
    if params.kinematics == "unicycle" and math.isfinite(f.heading):
        L = 0.08 * r0
        ax.annotate(
            "",
            xy=(f.robot[0] + L * math.cos(f.heading), f.robot[1] + L * math.sin(f.heading)),
            xytext=(f.robot[0], f.robot[1]),
            arrowprops={"arrowstyle": "->", "color": ROBOT_COLOR},
            zorder=5,
        )
    lim = 1.05 * r0
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ticks = [-r0, 0.0, r0]
    ax.set_xticks(ticks)
    ax.set_yticks(ticks)
    ax.tick_params(labelsize=style.MIN_FONT_PT, length=2, pad=1.5)
    xl, yl = style.axis_labels(params)
    if params.n == 3:
        xl += " (x-y projection)"
    if labels[0]:
        ax.set_xlabel(xl, fontsize=style.MIN_FONT_PT, labelpad=1)
    else:
        ax.tick_params(labelbottom=False)
    if labels[1]:
        ax.set_ylabel(yl, fontsize=style.MIN_FONT_PT, labelpad=0)
    else:
        ax.tick_params(labelleft=False)
    if legend:
        ax.legend(
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            borderaxespad=0.0,
            fontsize=style.MIN_FONT_PT,
            handlelength=1.0,
            borderpad=0.3,
            labelspacing=0.3,
        )
    return ax


# ----------------------------------------------------------------------------------- figure helpers


def agg_figure(figsize: tuple[float, float], dpi: float) -> Figure:
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


_NOTICE_GIVEN: list[bool] = []


def _pyplot() -> Any:
    """``matplotlib.pyplot``, for the ``"human"`` render mode's window only.

    Imported here, not at the top: importing pyplot picks a global backend (and may start a GUI toolkit),
    which a library must not do on import; every other figure of navgame is an Agg figure without pyplot.
    """
    import matplotlib.pyplot as plt  # local on purpose: see the docstring

    return plt


def display_available() -> tuple[bool, str]:
    """``(can_show, backend)``: whether pyplot can show a window, and matplotlib's backend.

    matplotlib reports a missing display by its backend choice: without ``$DISPLAY`` / ``$WAYLAND_DISPLAY`` its
    automatic choice falls back to the non-interactive ``"agg"``; a backend set explicitly (``MPLBACKEND=agg``)
    counts the same, third-party ``module://`` backends (Jupyter's inline) as able to show.
    """
    _pyplot()  # resolves the automatic backend choice
    backend = str(matplotlib.get_backend())
    interactive = set(backend_registry.list_builtin(BackendFilter.INTERACTIVE))
    name = backend.lower()
    return name in interactive or name.startswith("module://"), backend


def new_figure(human: bool = False, size: float = 5.0, dpi: float = 80) -> tuple[Any, Axes, bool]:
    """A square figure with one axes: an Agg figure, or a pyplot window for ``human``.

    The third value says whether a window was opened: without a display (:func:`display_available`) ``human``
    falls back to an Agg figure, with one notice per process (a ``UserWarning``).
    """
    if human:
        can_show, backend = display_available()
        if not can_show:
            if not _NOTICE_GIVEN:
                _NOTICE_GIVEN.append(True)
                warnings.warn(
                    f"render_mode='human' but no display is available (matplotlib backend {backend!r}): nothing "
                    "will be shown; use render_mode='rgb_array' for frames, or set DISPLAY / MPLBACKEND",
                    UserWarning,
                    stacklevel=3,
                )
            human = False
    if human:
        plt = _pyplot()
        plt.ion()
        fig, ax = plt.subplots(figsize=(size, size), dpi=dpi)
        return fig, ax, True
    fig = agg_figure((size, size), dpi)
    return fig, fig.add_subplot(1, 1, 1), False


def figure_to_rgb(fig: Figure) -> NDArray[np.uint8]:
    """The figure as an (H, W, 3) uint8 array."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]


def show_human(fig: Any, pause: float) -> None:
    """Show/refresh a pyplot window and process its events for ``pause`` seconds."""
    fig.canvas.draw_idle()
    _pyplot().pause(pause)


def close_figure(fig: Any, human: bool) -> None:
    """Close a figure made by :func:`new_figure`."""
    if human:
        _pyplot().close(fig)
