"""BatchSim: no tunnelling at large k, validity kept, continuous events, closed forms, determinism."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from navgame.core.world import SphereWorld
from navgame.game import scenarios
from navgame.game.starts import random_valid_start
from navgame.policies import make_adversary
from navgame.policies.adversaries import SwarmAdversary
from navgame.policies.controllers import ExternalController, GreedyController, NavFnController
from navgame.sim import CAPTURE, COLLISION, RUNNING, TIMEOUT, BatchSim, SimParams


def _run(sim: BatchSim, adv, record: bool = False, max_steps: int = 10_000):
    adv.reset(sim)
    frames = []
    for _ in range(max_steps):
        if sim.done.all():
            break
        sim.step(adv.act(sim))
        if record:
            s = sim.state
            frames.append((s.robot.copy(), s.obstacles.copy(), s.target.copy(), s.outcome.copy()))
    return frames


def _inside_any(params: SimParams, robot, obstacles) -> np.ndarray:
    d = np.linalg.norm(robot[:, None, :] - obstacles, axis=-1)
    inside_obs = np.any(d <= np.asarray(params.obstacle_radii), axis=-1)
    outside_ws = np.linalg.norm(robot, axis=-1) >= params.rho0
    return inside_obs | outside_ws


@pytest.mark.parametrize("adversary", ["swarm:nu1=3,nu2=5", "blocker", "random:hold=5"])
def test_no_tunnelling_at_k_1e4(adversary: str) -> None:
    """At k = 1e4 (repulsive layer ~1.5e-5 thick) and a coarse dt, the robot is never inside an obstacle
    or outside the workspace unless a collision was reported at that very step."""
    sc = scenarios.make("random", m=4, k=1e4, dt=0.1, horizon=300, speed_ratio=2.0)
    seeds = np.arange(48)
    sim = sc.make_sim()
    sim.reset(seeds, *sc.sample_start(seeds))
    frames = _run(sim, make_adversary(adversary), record=True)
    for robot, obst, _t, outcome in frames:
        bad = _inside_any(sc.params, robot, obst) & (outcome != COLLISION)
        assert not bad.any(), (
            f"robot inside an obstacle without a reported collision in worlds {np.where(bad)}"
        )


def test_navfn_never_collides_with_static_obstacles_at_large_k() -> None:
    sc = scenarios.make("random", m=4, k=1e4, dt=0.1, horizon=400, adversary="static")
    seeds = np.arange(64)
    sim = sc.make_sim()
    sim.reset(seeds, *sc.sample_start(seeds))
    _run(sim, make_adversary("static"))
    assert not np.any(sim.state.outcome == COLLISION)
    assert np.all(sim.state.min_clearance > 0)


def test_greedy_driving_into_an_obstacle_is_a_collision_not_a_stall() -> None:
    p = SimParams(obstacle_radii=(0.2,), horizon=200, dt=0.1, v_robot_max=1.0)
    sim = BatchSim(p, GreedyController())
    sim.reset([0], [[0.0, -0.8]], [[[0.0, 0.0]]], [[0.0, 0.7]])
    _run(sim, make_adversary("static"))
    assert sim.state.outcome[0] == COLLISION and sim.state.collided_with[0] == 1
    # straight line at speed 1 from y=-0.8 to the surface at y=-0.2: t = 0.6, i.e. the 6th-7th step
    assert sim.state.steps[0] in (6, 7)


def test_fast_obstacle_sweeping_over_the_robot_in_one_step_is_detected() -> None:
    """Closed form: an obstacle of radius 0.1 moving 1.0 in one step passes straight over the robot."""
    p = SimParams(obstacle_radii=(0.1,), v_obstacle_max=10.0, v_robot_max=1e-6, dt=0.1, separation=0.0)
    sim = BatchSim(p, ExternalController(lambda s: np.zeros((1, 2))))
    sim.reset([0], [[0.0, 0.0]], [[[-0.5, 0.0]]], [[0.0, 0.8]])
    sim.step(np.array([[[10.0, 0.0]]]))
    assert sim.state.outcome[0] == COLLISION


def test_time_to_capture_matches_straight_line_closed_form() -> None:
    """No obstacles, target at the origin: phi is radial, the robot runs straight at full speed."""
    p = SimParams(obstacle_radii=(), target_radius=0.1, v_robot_max=0.25, dt=0.01, horizon=1000)
    sim = BatchSim(p, NavFnController(k=5))
    sim.reset([0], [[0.6, 0.0]], np.zeros((1, 0, 2)), [[0.0, 0.0]])
    while not sim.done.all():
        sim.step(np.zeros((1, 0, 2)))
    assert sim.state.outcome[0] == CAPTURE
    assert sim.state.t[0] == pytest.approx((0.6 - 0.1) / 0.25, abs=0.011)


def test_obstacles_stay_valid_whatever_they_are_told() -> None:
    p = SimParams(obstacle_radii=(0.15, 0.15, 0.15), v_obstacle_max=5.0, dt=0.1, separation=0.03, horizon=40)
    seeds = np.arange(32)
    sim = BatchSim(p, NavFnController(k=10))
    sim.reset(seeds, *random_valid_start(p, seeds))
    g = np.random.default_rng(0)
    for _ in range(40):
        sim.step(g.normal(scale=5.0, size=(32, 3, 2)))
        s = sim.state
        w = SphereWorld(p.rho0, s.obstacles, sim.obstacle_radii, s.target, p.target_radius, validate=False)
        gaps, _ = w.gaps()
        assert gaps.min() >= p.separation - 1e-9


def test_speed_caps() -> None:
    sc = scenarios.make("fig4", dt=0.05, horizon=50)
    seeds = np.arange(16)
    sim = sc.make_sim()
    sim.reset(seeds, *sc.sample_start(seeds))
    adv = make_adversary("swarm:gain=100")
    adv.reset(sim)
    for _ in range(50):
        r0, o0 = sim.state.robot.copy(), sim.state.obstacles.copy()
        running = sim.state.outcome == RUNNING
        sim.step(adv.act(sim))
        dr = np.linalg.norm(sim.state.robot - r0, axis=-1)[running]
        do = np.linalg.norm(sim.state.obstacles - o0, axis=-1)[running]
        assert np.all(dr <= sc.params.v_robot_max * sc.params.dt * (1 + 1e-9))
        assert np.all(do <= sc.params.v_obstacle_max * sc.params.dt * (1 + 1e-9))


def test_same_seed_same_episode_whatever_the_batch() -> None:
    sc = scenarios.make("random", m=3, adversary="random")

    def episode(seeds: np.ndarray, which: int):
        sim = sc.make_sim()
        sim.reset(seeds, *sc.sample_start(seeds))
        frames = _run(sim, make_adversary("random:hold=3"), record=True, max_steps=200)
        i = int(np.where(seeds == which)[0][0])
        return np.stack([f[0][i] for f in frames]), sim.state.outcome[i], sim.state.steps[i]

    a = episode(np.array([7]), 7)
    b = episode(np.arange(300), 7)  # parallel kernel path, other worlds around it
    n = min(len(a[0]), len(b[0]))
    assert np.array_equal(a[0][: int(a[2])], b[0][: int(a[2])]) and n >= a[2]
    assert a[1] == b[1] and a[2] == b[2]


def test_unicycle_sphero_lab_captures_and_turns() -> None:
    sc = scenarios.make("sphero_lab")
    seeds = np.arange(8)
    sim = sc.make_sim()
    sim.reset(seeds, *sc.sample_start(seeds), heading=-np.pi / 2)  # facing away from the target
    _run(sim, make_adversary(sc.adversary))
    assert np.all(sim.state.outcome == CAPTURE)
    assert np.all(np.abs(sim.state.heading + np.pi / 2) > 1.0)  # it had to turn round


def test_timeout_after_horizon() -> None:
    sc = scenarios.make("swarm4", horizon=30)
    seeds = np.arange(4)
    sim = sc.make_sim()
    sim.reset(seeds, *sc.sample_start(seeds))
    _run(sim, make_adversary(sc.adversary))
    assert np.all((sim.state.outcome == TIMEOUT) == (sim.state.steps == 30))


def test_bad_commands_are_rejected() -> None:
    sc = scenarios.make("fig4")
    sim = sc.make_sim()
    sim.reset([0], *sc.sample_start([0]))
    with pytest.raises(ValueError, match="shape"):
        sim.step(np.zeros((1, 3, 2)))
    with pytest.raises(ValueError, match="NaN"):
        sim.step(np.full((1, 2, 2), np.nan))


def test_swarm_force_is_the_negated_gradient_of_the_potential() -> None:
    """Finite differences of sum_j V(d_ij) against SwarmAdversary.force."""
    sc = scenarios.make("swarm4")
    sim = sc.make_sim()
    sim.reset([3], *sc.sample_start([3]))
    adv = SwarmAdversary(nu1=2.0, nu2=4.0, w_robot=0.7, w_target=1.3)
    f = adv.force(sim)[0]
    s = sim.state
    r0 = sc.params.rho0

    def total(i: int, pos: np.ndarray) -> float:
        pts = [s.obstacles[0, j] / r0 for j in range(sc.params.m) if j != i]
        w = [1.0] * len(pts) + [0.7, 1.3]
        pts += [s.robot[0] / r0, s.target[0] / r0]
        tot = 0.0
        for wj, q in zip(w, pts):
            d = np.linalg.norm(pos - q)
            tot += wj * (1 / (2.0 * d) ** 2 + np.log(4.0 * d) ** 2)
        return tot

    h = 1e-6
    for i in range(sc.params.m):
        x = s.obstacles[0, i] / r0
        g = np.array([(total(i, x + h * e) - total(i, x - h * e)) / (2 * h) for e in np.eye(2)])
        np.testing.assert_allclose(f[i], -g, rtol=1e-5, atol=1e-6)


def test_per_world_speed_caps_equal_separate_runs() -> None:
    """All speed ratios of a sweep in one batch (BatchSim.set_speed_caps) give the same episodes as one
    batch per ratio."""
    sc = scenarios.make("swarm4", horizon=150)
    seeds = np.arange(6)
    ratios = np.array([1.5, 2.0, 2.5, 3.0, 3.5, 4.0])
    sim = sc.make_sim()
    sim.reset(seeds, *sc.sample_start(seeds))
    sim.set_speed_caps(np.arange(6), v_obstacle_max=sc.params.v_robot_max / ratios)
    _run(sim, make_adversary(sc.adversary))
    for i, r in enumerate(ratios):
        one = scenarios.make("swarm4", horizon=150, speed_ratio=float(r))
        s1 = one.make_sim()
        s1.reset(seeds[i : i + 1], *one.sample_start(seeds[i : i + 1]))
        _run(s1, make_adversary(one.adversary))
        assert s1.state.outcome[0] == sim.state.outcome[i] and s1.state.steps[0] == sim.state.steps[i]
        np.testing.assert_allclose(s1.state.robot[0], sim.state.robot[i], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="caps"):
        sim.set_speed_caps([0], v_robot_max=[np.nan])


@pytest.mark.parametrize("adversary", ["random:hold=20", "blocker"])
def test_fast_navfn_robot_is_never_caught_at_large_k(adversary: str) -> None:
    """Remark 2 of the paper: with enough control authority (ratio 4) the navigation-function robot avoids
    moving obstacles. At k = 1e4 the repulsive layer is ~1.5e-5 thick; a step-based integrator with a fixed
    dt of 0.05 (even with clearance-bounded substeps in the world frame) lets obstacles run the robot over."""
    sc = scenarios.make("fig4", k=1e4, speed_ratio=4.0)
    seeds = np.arange(200)
    sim = sc.make_sim()
    sim.reset(seeds, *sc.sample_start(seeds))
    _run(sim, make_adversary(adversary))
    assert not np.any(sim.state.outcome == COLLISION), np.where(sim.state.outcome == COLLISION)
    assert np.all(sim.state.outcome == CAPTURE)


def test_first_simulator_with_a_cold_numba_cache_says_it_compiles_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    """The Python API's first simulator tells a library user (the ``navgame`` logger, WARNING) that numba is
    compiling when the cache holds no kernel; once per process, and never with a warm cache."""
    import logging

    from navgame import jit
    from navgame.game.scenarios import make

    monkeypatch.setattr(jit, "_CHECKED", [False])  # a fresh process
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cold"))
    caplog.set_level(logging.WARNING, logger="navgame")
    sc = make("fig4")
    sc.make_sim()
    sc.make_sim()
    said = [r for r in caplog.records if r.name == "navgame" and "compiling numba kernels" in r.getMessage()]
    assert len(said) == 1 and said[0].levelno == logging.WARNING
    # a warm cache (a kernel index in it): nothing, even in a fresh process
    caplog.clear()
    warm = tmp_path / "warm" / "navgame" / "sim"
    warm.mkdir(parents=True)
    (warm / "kernel.step_serial-1.py311.nbi").write_bytes(b"")
    monkeypatch.setattr(jit, "_CHECKED", [False])
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "warm"))
    sc.make_sim()
    assert not [r for r in caplog.records if "compiling numba kernels" in r.getMessage()]


def test_python_api_notice_reaches_stderr_without_logging_set_up(tmp_path: Path) -> None:
    """A script that only builds simulators (no compile needed) sees the notice once on stderr, nothing else."""
    import os
    import subprocess
    import sys

    code = "from navgame.game.scenarios import make\nmake('fig4').make_sim()\nmake('swarm4').make_sim()\n"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cold")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip().splitlines() == [
        "compiling numba kernels (first run after an install or an edit, about a minute)..."
    ]
