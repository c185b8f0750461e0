"""What the PettingZoo env's ``render()`` draws: the world of its batch of one with the trails of the
episode so far (and phi contours on request), as an RGB array or in a window (:mod:`navgame.viz.world`)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.sim import OUTCOME_NAMES, SimParams, SimState

__all__ = ["EnvRenderer"]

Position = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


class EnvRenderer:
    """The figure, window and trails of one env (``mode``: ``"human"`` or ``"rgb_array"``; ``contours``:
    ``True`` for phi contours at ``report_k``, a number for that k, ``False`` for none)."""

    def __init__(self, mode: str, contours: bool | float, fps: float) -> None:
        self.mode = mode
        self.contours = contours
        self.fps = float(fps)
        self.history: list[Position] = []
        self._fig: Any = None
        self._ax: Any = None
        self._human = False

    def start(self, s: SimState) -> None:
        """A new episode: the trails start at the state's positions."""
        self.history = [(s.robot[0].copy(), s.obstacles[0].copy(), s.target[0].copy())]

    def record(self, s: SimState) -> None:
        """One more step of the trails."""
        self.history.append((s.robot[0].copy(), s.obstacles[0].copy(), s.target[0].copy()))

    def draw(self, s: SimState, params: SimParams, name: str) -> NDArray[np.uint8] | None:
        """Draw world 0 of ``s``: an (H, W, 3) uint8 array for ``"rgb_array"``, ``None`` after showing it in
        the window for ``"human"`` (or when there is no display)."""
        drawing = _drawing()
        if self._fig is None:
            self._fig, self._ax, self._human = drawing.new_figure(human=self.mode == "human")
        if self.mode == "human" and not self._human:
            return None  # no display (new_figure said so once): frames nobody sees would only cost time
        ax = self._ax
        ax.clear()
        hist = self.history
        trails = {
            "robot": np.array([h[0] for h in hist]),
            "obstacles": np.array([h[1] for h in hist]),
            "target": np.array([h[2] for h in hist]),
        }
        ck: float | None = None
        if self.contours is True:
            ck = params.report_k
        elif self.contours not in (False, None):
            ck = float(self.contours)
        frame = drawing.Frame(
            robot=s.robot[0].copy(),
            obstacles=s.obstacles[0].copy(),
            target=s.target[0].copy(),
            t=float(s.t[0]),
            phi=float(s.phi[0]),
            heading=float(s.heading[0]),
        )
        drawing.draw_world(ax, frame, params, trails=trails, contours_k=ck)
        ax.set_title(
            f"{name}  t = {frame.t:.2f}  phi = {frame.phi:.3f}  [{OUTCOME_NAMES[int(s.outcome[0])]}]"
        )
        if self.mode == "human":
            drawing.show_human(self._fig, 1.0 / self.fps)
            return None
        return drawing.figure_to_rgb(self._fig)

    def close(self) -> None:
        """Close the figure (if any)."""
        if self._fig is not None:
            _drawing().close_figure(self._fig, self._human)
            self._fig = None
            self._ax = None


def _drawing() -> Any:
    """:mod:`navgame.viz.world`, imported when an env first renders: it imports matplotlib, which would add
    about 0.6 s (nearly double) to importing the env for every env that never renders (training workers,
    SuperSuit copies)."""
    from navgame.viz import world  # local on purpose: see the docstring

    return world
