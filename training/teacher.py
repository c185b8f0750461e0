"""Teacher labels for distilling a search into a joint adversary: DAgger's mixed rollouts
(:func:`teacher_labels`), the labels they give (:class:`Labels`) and which robots a scenario fits
(:func:`fits`). :mod:`training.distill` trains the student on them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navgame.game.scenarios import Scenario
from navgame.policies import make_adversary, make_controller
from navgame.policies.joint import JointAdversary, joint_obs_dim, joint_observations, joint_targets
from navgame.sim import CAPTURE, BatchSim

__all__ = ["Labels", "fits", "start_worlds", "teacher_labels"]


@dataclass
class Labels:
    """Teacher labels: observations (N, d), targets (N, slots, n) in [-1, 1], present slots (N, slots),
    weights (N,)."""

    obs: np.ndarray
    act: np.ndarray
    present: np.ndarray
    weight: np.ndarray

    @classmethod
    def concat(cls, parts: list[Labels]) -> Labels:
        return cls(
            *(np.concatenate([getattr(p, f) for p in parts]) for f in ("obs", "act", "present", "weight"))
        )

    def save(self, path: Path) -> None:
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez_compressed(tmp, obs=self.obs, act=self.act, present=self.present, weight=self.weight)
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> Labels:
        try:
            with np.load(path) as d:
                return cls(d["obs"], d["act"], d["present"], d["weight"])
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(
                f"labels {str(path)!r} are unreadable ({exc}); delete that round's folder and --resume"
            ) from None


def start_worlds(scen: Scenario, robot: str, seeds: np.ndarray, ratios: np.ndarray) -> BatchSim:
    """A batch of ``scen`` against ``robot`` from the starts ``seeds``, world ``i`` at speed ratio ``ratios[i]``
    (the robot's cap the scenario's, the obstacles' cap over the ratio)."""
    sim = scen.make_sim(make_controller(robot))
    sim.reset(seeds, *scen.sample_start(seeds))
    vr = sim.v_robot_max.copy()
    sim.set_speed_caps(np.arange(seeds.size), v_obstacle_max=vr / ratios)
    return sim


def teacher_labels(
    scen: Scenario,
    robot: str,
    teacher: str,
    seeds: np.ndarray,
    ratios: np.ndarray,
    student: JointAdversary | None,
    beta: float,
    slots: int,
    label_every: int = 1,
    capture_weight: float = 1.0,
    rng: np.random.Generator | None = None,
    action: str = "velocity",
) -> tuple[Labels, np.ndarray]:
    """DAgger's rollouts with mixing (module docstring): the teacher plays every step of every world, and each
    world executes the student's command instead with probability ``1 - beta`` per step (``student`` None or
    ``beta`` 1: the teacher alone); every ``label_every``-th state is labelled with the teacher's command.
    Returns the labels and per world whether the robot was blocked."""
    sim = start_worlds(scen, robot, seeds, ratios)
    adv = make_adversary(teacher)
    adv.reset(sim)
    mix = student is not None and beta < 1
    if mix:
        assert student is not None
        student.reset(sim)
    rng = rng if rng is not None else np.random.default_rng(0)
    m, n = sim.params.m, sim.params.n
    obs, act, world = [], [], []
    k = 0
    while not sim.done.all() and int(sim.state.steps.max()) < sim.params.horizon:
        vel = np.asarray(adv.act(sim), np.float64)
        if k % label_every == 0:
            live = np.flatnonzero(~sim.done)
            obs.append(joint_observations(sim, slots)[live])
            act.append(joint_targets(sim, vel, slots, action)[live])
            world.append(live)
        if mix:
            assert student is not None
            own = rng.random(sim.batch_size) >= beta
            vel = np.where(own[:, None, None], np.asarray(student.act(sim), np.float64), vel)
        sim.step(vel)
        k += 1
    blocked = sim.state.outcome != CAPTURE
    if not obs:
        d = joint_obs_dim(n, slots)
        empty = Labels(
            np.zeros((0, d), np.float32),
            np.zeros((0, slots, n), np.float32),
            np.zeros((0, slots), bool),
            np.zeros(0, np.float32),
        )
        return empty, blocked
    w_idx = np.concatenate(world)
    present = np.zeros((w_idx.size, slots), bool)
    present[:, :m] = True
    weight = np.where(blocked[w_idx], 1.0, capture_weight).astype(np.float32)
    return Labels(np.concatenate(obs), np.concatenate(act), present, weight), blocked


def fits(scen: Scenario, robot: str) -> bool:
    """Whether ``robot`` can drive in ``scen`` (a learned robot observes a fixed obstacle count)."""
    try:
        sim = scen.make_sim(make_controller(robot))
        seeds = np.zeros(1, np.int64)
        sim.reset(seeds, *scen.sample_start(seeds))
        sim.step(np.zeros(sim.state.obstacles.shape))
    except ValueError:
        return False
    return True
