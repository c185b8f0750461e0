"""phi at the robot against time (the paper's Fig. 7) from a recorded episode: :func:`plot_phi`, with the phi
of noisy position measurements beside it (:func:`measured_phi`). ``navgame render --phi`` and ``navgame
figures`` draw it; the episode is :func:`navgame.viz.render.record`'s."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.core.navfn import evaluate
from navgame.core.world import SphereWorld
from navgame.viz import style
from navgame.viz.render import Trajectory
from navgame.viz.world import agg_figure

__all__ = ["plot_phi", "measured_phi"]

FloatArray = NDArray[np.float64]


def measured_phi(traj: Trajectory, noise: float, seed: int = 0) -> FloatArray:
    """phi recomputed from positions measured with Gaussian noise (the paper's Fig. 7 "measured" curve).

    Every recorded position (robot, obstacles, target) gets independent noise of standard deviation ``noise``
    (world units: cm in the lab) per coordinate; phi at ``report_k`` is evaluated, as the simulator does, on
    the world scaled to ``rho0 = 1``. A measurement inside an obstacle or outside the workspace reads 1 (phi's
    maximum), one inside the target sphere its (small) value there. Deterministic given ``seed``.
    """
    if not (noise >= 0 and math.isfinite(noise)):
        raise ValueError(f"noise must be a finite standard deviation >= 0, got {noise}")
    p = traj.params
    gen = np.random.default_rng(seed)
    T = traj.t.shape[0]
    r0 = p.rho0
    robot = traj.robot + gen.normal(0.0, noise, traj.robot.shape)
    obst = traj.obstacles + gen.normal(0.0, noise, traj.obstacles.shape)
    targ = traj.target + gen.normal(0.0, noise, traj.target.shape)
    world = SphereWorld(
        1.0, obst / r0, np.asarray(p.obstacle_radii) / r0, targ / r0, p.target_radius / r0, validate=False
    )
    with np.errstate(all="ignore"):
        phi = np.asarray(evaluate(world, robot / r0, float(p.report_k)).phi, np.float64).reshape(T)
    return np.clip(np.where(np.isfinite(phi), phi, 1.0), 0.0, 1.0)


def plot_phi(
    traj: Trajectory,
    path: str | Path,
    *,
    noise: float | None = None,
    noise_seed: int = 0,
    log: bool = False,
    dpi: float = style.DPI,
) -> Path:
    """phi at the robot against time in seconds (as the paper's Fig. 7), in three panels: phi, phi on a log
    axis (the tracking phase near 0) and ``1 - phi`` on a log axis (so that values near 1, a blocked robot's,
    stay distinguishable). With ``noise`` (world units:
    cm in the lab) the phi recomputed from noisy position measurements (:func:`measured_phi`) is drawn beside
    the noiseless one, as the paper's measured and simulated curves. ``log``: the first panel's axis is
    logarithmic too.

    The figure is :data:`navgame.viz.style.FULL_WIDTH` by 2.9 inches (1400 x 580 pixels); writes the PNG
    ``path`` and a PDF beside it and returns the PNG's path.
    """
    unit = style.length_unit(traj.params) or "rho0"
    with style.context():
        fig = agg_figure((style.FULL_WIDTH, 2.9), dpi)
        ax, axl, ax1 = fig.subplots(1, 3)
        tiny = 1e-12
        curves: list[tuple[FloatArray, str, dict[str, Any]]] = []
        if noise is not None and noise > 0:
            curves.append(
                (
                    measured_phi(traj, noise, noise_seed),
                    f"measured (noise {noise:g} {unit})",
                    {"color": style.ROBOT_COLOR, "lw": 0.7, "alpha": 0.85},
                )
            )
            curves.append((traj.phi, "simulated (noiseless)", {"color": "black", "lw": 0.9}))
        else:
            curves.append((traj.phi, "phi at the robot", {"color": style.ROBOT_COLOR, "lw": 1.2}))
        for y, label, kw in curves:
            ax.plot(traj.t, y, label=label, **kw)
            axl.plot(traj.t, np.maximum(y, tiny), **kw)
            ax1.plot(traj.t, np.maximum(1.0 - y, tiny), **kw)
        if log:
            ax.set_yscale("log")
        else:
            ax.set_ylim(-0.02, 1.02)
        axl.set_yscale("log")
        ax1.set_yscale("log")
        low = [float(np.nanmin(np.maximum(y, tiny))) for y, _l, _k in curves]
        axl.set_ylim(max(tiny, min(low) / 3), 2.0)
        lo = float(np.nanmin(np.maximum(1.0 - traj.phi, tiny)))
        ax1.set_ylim(max(tiny, lo / 3), 2.0)
        cap = traj.first_capture()
        for a in (ax, axl, ax1):
            a.set_xlabel("t [s]")
            a.grid(alpha=0.3)
            a.set_xlim(0, float(traj.t[-1]) if traj.t[-1] > 0 else 1.0)
            if cap is not None:
                a.axvline(
                    cap,
                    color="0.4",
                    ls=":",
                    lw=1.0,
                    label=f"first capture ({cap:.1f} s)" if a is ax else None,
                )
        ax.set_ylabel(r"$\varphi(x(t), t)$")
        axl.set_ylabel(r"$\varphi$ (log axis)")
        ax1.set_ylabel(r"$1 - \varphi$ (log axis)")
        ax.set_title(f"(a) phi (k = {traj.params.report_k:g})", fontsize=8.5)
        axl.set_title("(b) phi near 0", fontsize=8.5)
        ax1.set_title("(c) 1 - phi: near 1", fontsize=8.5)
        title = f"{traj.scenario}: phi at the robot, seed {traj.seed}: {traj.outcome_text()}"
        fig.suptitle(style.wrap_title(title, style.FULL_WIDTH, 9.0), fontsize=9.0, y=0.985, va="top")
        h, lab = ax.get_legend_handles_labels()
        fig.legend(
            h,
            lab,
            loc="upper center",
            ncol=len(h),
            bbox_to_anchor=(0.5, 0.91),
            fontsize=style.MIN_FONT_PT,
            borderaxespad=0.0,
        )
        fig.subplots_adjust(left=0.075, right=0.985, bottom=0.15, top=0.74, wspace=0.42)
        out = Path(path)
        style.save(fig, out)
    return out
