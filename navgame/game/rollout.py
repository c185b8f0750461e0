"""The episode loop, written once: the benchmark, the evaluations of learned adversaries and robots,
rendering and the swarm calibration all run their episodes through :func:`rollout`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.game.scenarios import Scenario
from navgame.policies import Adversary, Controller, make_adversary, make_controller
from navgame.sim import CAPTURE, COLLISION, TIMEOUT, BatchSim

__all__ = ["Episodes", "rollout"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Episodes:
    """The end of B episodes (copies of the simulator's final state), one row per seed."""

    seeds: NDArray[np.int64]
    outcome: NDArray[np.int8]
    """:class:`navgame.sim.Outcome` codes."""
    steps: NDArray[np.int64]
    t: FloatArray
    min_clearance: FloatArray
    phi: FloatArray
    collided_with: NDArray[np.int64]

    @property
    def captures(self) -> int:
        """Number of captures."""
        return int(np.sum(self.outcome == CAPTURE))

    @property
    def collisions(self) -> int:
        """Number of collisions."""
        return int(np.sum(self.outcome == COLLISION))

    @property
    def timeouts(self) -> int:
        """Number of timeouts (the robot was blocked)."""
        return int(np.sum(self.outcome == TIMEOUT))

    def __len__(self) -> int:
        return int(self.seeds.shape[0])


def rollout(
    scenario: Scenario,
    controller: str | Controller | None,
    adversary: str | Adversary | None,
    seeds: ArrayLike,
    *,
    v_robot_max: ArrayLike | None = None,
    v_obstacle_max: ArrayLike | None = None,
    on_step: Callable[[BatchSim], None] | None = None,
    max_steps: int | None = None,
    starts: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
) -> Episodes:
    """Run one episode per seed in one :class:`BatchSim` until every world has ended.

    Parameters
    ----------
    scenario:
        The scenario (its start distribution, target motion and horizon).
    controller, adversary:
        Specs or objects; ``None``: the scenario's own.
    seeds:
        (B,) episode seeds: world ``b`` starts at ``scenario.sample_start(seeds)[b]``.
    v_robot_max, v_obstacle_max:
        Per-world speed caps (B,) or scalars (default: the scenario's), e.g. every ratio of a sweep in one batch.
    on_step:
        Called with the simulator after the reset and after every step (recording, rendering).
    max_steps:
        Stop after this many steps even if worlds are still running (the horizon still applies).
    starts:
        (robot, obstacles, target) to start from instead of ``scenario.sample_start(seeds)`` (validated).
    """
    ctrl = make_controller(controller if controller is not None else scenario.controller)
    adv = make_adversary(adversary if adversary is not None else scenario.adversary)
    seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
    sim = scenario.make_sim(ctrl)
    state = sim.reset(seeds, *(scenario.sample_start(seeds) if starts is None else starts))
    if v_robot_max is not None or v_obstacle_max is not None:
        B = seeds.shape[0]
        vr = None if v_robot_max is None else np.broadcast_to(np.asarray(v_robot_max, np.float64), (B,))
        vo = None if v_obstacle_max is None else np.broadcast_to(np.asarray(v_obstacle_max, np.float64), (B,))
        sim.set_speed_caps(np.arange(B), vr, vo)
    adv.reset(sim)
    if on_step is not None:
        on_step(sim)
    limit = scenario.params.horizon if max_steps is None else int(max_steps)
    if limit < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    for _ in range(limit):
        if sim.done.all():
            break
        sim.step(adv.act(sim))
        if on_step is not None:
            on_step(sim)
    return Episodes(
        seeds=seeds.copy(),
        outcome=state.outcome.copy(),
        steps=state.steps.copy(),
        t=state.t.copy(),
        min_clearance=state.min_clearance.copy(),
        phi=state.phi.copy(),
        collided_with=state.collided_with.copy(),
    )
