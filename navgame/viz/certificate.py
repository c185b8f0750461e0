"""Drawing a tuning certificate: contours of ``phi`` on a 2-D world and the critical points found.

The figure is an Agg :class:`matplotlib.figure.Figure` (no pyplot, no global backend change), so this works
headless and inside other programs' matplotlib sessions; matplotlib is imported when a picture is drawn.

==========================  ==============================================================================
function                    what it does
==========================  ==============================================================================
:func:`plot_certificate`    ``phi`` at one ``k`` with its critical points off the target sphere, to a file
==========================  ==============================================================================

Command line: ``navgame certify fig4 --plot phi_fig4.png --plot-k 10``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from navgame.certify import Certificate, critical_points
from navgame.core.navfn import phi
from navgame.viz import style

__all__ = ["plot_certificate", "TARGET_COLOR", "OBSTACLE_COLOR", "CRITICAL_POINT_MARKS"]

TARGET_COLOR = style.TARGET_COLOR
"""Outline of the target sphere."""
OBSTACLE_COLOR = "0.35"
"""Fill of the obstacles (grey: the contours carry the colour)."""
CRITICAL_POINT_MARKS = {"saddle": ("x", "w"), "minimum": ("v", "tab:orange"), "maximum": ("^", "tab:pink")}
"""Critical-point kind -> (marker, colour); other kinds (degenerate) are drawn as white circles."""


def plot_certificate(
    cert: Certificate, k: float, path: str | Path, *, title: str = "", grid: int = 400
) -> list[Path]:
    """Contours of ``phi`` on the 2-D world of ``cert`` at ``k``, with its critical points off the target
    sphere (found by :func:`navgame.certify.critical_points`: saddles x, spurious minima v, maxima ^).

    Axes are in units of the workspace radius (``x / rho0``, ``y / rho0``).

    :param cert: a certificate of a 2-D world (:func:`navgame.certify.certify`)
    :param k: the tuning parameter of the picture (e.g. ``cert.k_provable``)
    :param path: the image file to write (its suffix picks the format, e.g. ``.png``; a raster file gets a
        PDF beside it, :func:`navgame.viz.style.save`)
    :param title: a second title line (e.g. the world's name)
    :param grid: grid points per axis for the contours
    :returns: the files written (the image, and the PDF beside a raster image)
    :raises ValueError: for a world that is not 2-D
    """

    world = cert.world
    if world.n != 2:
        raise ValueError(
            f"the certificate plot draws 2-D worlds only, this world has n = {world.n}; drop --plot"
        )
    r0 = world.rho0
    xs = np.linspace(-r0, r0, grid)
    X, Y = np.meshgrid(xs, xs)
    P = phi(world, np.stack([X, Y], axis=-1), k)
    Xs, Ys = X / r0, Y / r0  # drawn in units of rho0
    with style.context():
        fig = Figure(figsize=(4.6, 4.2), dpi=style.DPI)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0.13, 0.25, 0.62, 0.62))
        cax = fig.add_axes((0.79, 0.25, 0.03, 0.62))
        levels = np.linspace(0, 1, 21)
        cs = ax.contourf(Xs, Ys, np.where(np.isnan(P), np.nan, P), levels=levels, cmap="viridis")
        ax.contour(Xs, Ys, P, levels=levels, colors="k", linewidths=0.3)
        fig.colorbar(cs, cax=cax, label=r"navigation function $\varphi$", ticks=np.linspace(0, 1, 6))
        ax.add_patch(Circle((0, 0), 1.0, fill=False, lw=1.5, color=style.WORKSPACE_COLOR))
        for c, r in zip(world.obstacle_centers, world.obstacle_radii):
            ax.add_patch(Circle(tuple(c / r0), r / r0, color=OBSTACLE_COLOR))
        ax.add_patch(
            Circle(
                tuple(world.target_center / r0),
                world.target_radius / r0,
                fill=False,
                lw=2,
                color=TARGET_COLOR,
                label="target sphere",
            )
        )
        for pt in critical_points(world, k).points:
            if pt.in_target:
                continue
            mk, col = CRITICAL_POINT_MARKS.get(pt.kind, ("o", "w"))
            ax.plot(
                pt.x[0] / r0, pt.x[1] / r0, mk, color=col, ms=7, mec="k", ls="none", label=f"{pt.kind} of phi"
            )
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles))
        fig.legend(
            list(uniq.values()),
            list(uniq.keys()),
            loc="lower center",
            ncol=min(4, len(uniq)),
            bbox_to_anchor=(0.45, 0.06),
            fontsize=style.MIN_FONT_PT,
        )
        ax.set_title(
            f"phi at k = {k:g}; provable k = {cert.k_provable}" + (f"\n{title}" if title else ""), fontsize=9
        )
        ax.set_xlabel(r"$x\,/\,\rho_0$")
        ax.set_ylabel(r"$y\,/\,\rho_0$")
        ax.set_aspect("equal")
        ax.set_xlim(-1.05, 1.05)
        ax.set_ylim(-1.05, 1.05)
        return style.save(fig, path)
