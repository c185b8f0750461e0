"""Scenarios: they build, their starts are valid and seeded, overrides behave, and the swarm calibration holds."""

from __future__ import annotations

import numpy as np
import pytest

from navgame.core.world import SphereWorld
from navgame.game.scenarios import Scenario, make, names
from navgame.policies import make_adversary
from navgame.sim import CAPTURE, COLLISION, BatchSim


def _run(sc: Scenario, seeds: np.ndarray) -> np.ndarray:
    """Outcome codes of the scenario's own adversary and controller on ``seeds`` (one batch)."""
    sim = sc.make_sim()
    sim.reset(seeds, *sc.sample_start(seeds))
    adv = make_adversary(sc.adversary)
    adv.reset(sim)
    while not sim.done.all():
        sim.step(adv.act(sim))
    return sim.state.outcome.copy()


def _assert_valid_start(sc: Scenario, robot: np.ndarray, obst: np.ndarray, targ: np.ndarray) -> None:
    p = sc.params
    B = robot.shape[0]
    assert robot.shape == (B, p.n) and obst.shape == (B, p.m, p.n) and targ.shape == (B, p.n)
    w = SphereWorld(p.rho0, obst, np.asarray(p.obstacle_radii), targ, p.target_radius, p.separation, False)
    assert np.all(w.is_valid())
    assert np.all(w.contains(robot))


@pytest.mark.parametrize("name", names())
def test_scenario_builds_and_default_start_is_valid(name: str) -> None:
    sc = make(name)
    assert sc.name == name
    assert sc.description and sc.shows
    seeds = np.arange(4)
    start = sc.sample_start(seeds)
    _assert_valid_start(sc, *start)
    sim = sc.make_sim()
    sim.reset(seeds, *start)  # validates again
    assert isinstance(sim, BatchSim) and sim.batch_size == 4
    make_adversary(sc.adversary)
    if sc.robot is not None:  # the nominal (unjittered) start is valid too
        nominal = sc.with_overrides(jitter=0.0, nominal=True)
        r, o, t = nominal.sample_start([0])
        _assert_valid_start(nominal, r, o, t)
        np.testing.assert_array_equal(r[0], sc.robot)


def test_unknown_scenario_is_an_error() -> None:
    with pytest.raises(ValueError, match="fig4"):
        make("fig99")


def test_unknown_override_raises_type_error_naming_valid_ones() -> None:
    with pytest.raises(TypeError) as exc:
        make("fig4", bogus=1)
    msg = str(exc.value)
    assert "bogus" in msg
    for valid in ("speed_ratio", "horizon", "k", "adversary", "jitter"):
        assert valid in msg


@pytest.mark.parametrize("ratio", [0.25, 1.5, 2.0, 3.0, 8.0])
def test_speed_ratio_override_keeps_the_robot_speed(ratio: float) -> None:
    """The benchmark's rule: the robot's speed is the same at every ratio, the obstacles' is v_robot / ratio."""
    sc = make("swarm4", speed_ratio=ratio)
    assert sc.params.v_obstacle_max == pytest.approx(sc.params.v_robot_max / ratio)
    assert sc.speed_ratio == pytest.approx(ratio)
    assert sc.params.v_robot_max == make("swarm4").params.v_robot_max == 0.3
    # the horizon lets the robot cross the workspace many times over at every ratio: a timeout means blocked
    assert sc.params.horizon * sc.params.dt * sc.params.v_robot_max >= 8 * 2 * sc.params.rho0


def test_k_override_rewrites_the_controller() -> None:
    sc = make("fig4", k=7)
    assert sc.k == 7.0
    assert sc.controller.startswith("navfn:") and "k=7" in sc.controller


def test_fig4_fig5_differ_only_in_speed_ratio() -> None:
    f4, f5 = make("fig4"), make("fig5")
    assert f4.speed_ratio == pytest.approx(3.0) and f5.speed_ratio == pytest.approx(2.0)
    assert f4.params.replace(v_obstacle_max=f5.params.v_obstacle_max) == f5.params
    assert (f4.adversary, f4.controller, f4.robot, f4.obstacles, f4.target, f4.jitter, f4.distribution) == (
        f5.adversary, f5.controller, f5.robot, f5.obstacles, f5.target, f5.jitter, f5.distribution,
    )  # fmt: skip


@pytest.mark.parametrize("name", [n for n in names() if n != "random"])
def test_jittered_starts_valid_and_seed_deterministic(name: str) -> None:
    sc = make(name)
    seeds = np.arange(32)
    a = sc.sample_start(seeds)
    b = sc.sample_start(seeds)
    _assert_valid_start(sc, *a)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    # batch-independent: a world's start depends on its seed only
    one = sc.sample_start([5])
    for x, y in zip(a, one):
        np.testing.assert_array_equal(x[5], y[0])
    assert not np.allclose(a[0][0], a[0][1])  # different seeds, different starts
    if sc.jitter > 0:
        nom = sc.with_overrides(nominal=True).sample_start(seeds)[0]
        assert np.all(np.abs(nom - np.asarray(sc.robot)) <= sc.jitter * sc.params.rho0 + 1e-12)


@pytest.mark.parametrize("name", ["swarm4", "fig4"])
def test_start_distribution_samples_its_documented_regions(name: str) -> None:
    """Every start lies in the documented regions (independent geometry), and the games really differ."""
    sc = make(name)
    d = sc.distribution
    assert d is not None
    robot, obst, targ = sc.sample_start(np.arange(3000))
    _assert_valid_start(sc, robot, obst, targ)

    def polar(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.linalg.norm(x, axis=-1), np.degrees(np.arctan2(x[..., 1], x[..., 0]))

    for pts, reg in ((robot, d.robot), (targ, d.target)):
        r, ang = polar(pts)
        assert np.all((r >= reg.r_min - 1e-12) & (r <= reg.r_max + 1e-12))
        dev = (ang - reg.angle + 180) % 360 - 180
        assert np.all(np.abs(dev) <= reg.half_width + 1e-9)
        assert (
            np.ptp(r) > 0.5 * (reg.r_max - reg.r_min) and np.ptp(dev) > reg.half_width
        )  # spread, not one point
    seg = targ - robot
    rel = obst - robot[:, None]
    s = np.einsum("bjn,bn->bj", rel, seg) / np.einsum("bn,bn->b", seg, seg)[:, None]
    lat = (
        np.abs(rel[..., 0] * seg[:, None, 1] - rel[..., 1] * seg[:, None, 0])
        / np.linalg.norm(seg, axis=-1)[:, None]
    )
    assert np.all((s >= d.along[0] - 1e-9) & (s <= d.along[1] + 1e-9)) and np.all(lat <= d.lateral + 1e-9)


def test_random_scenario_starts_are_seeded() -> None:
    sc = make("random", m=3)
    a = sc.sample_start(np.arange(8))
    _assert_valid_start(sc, *a)
    np.testing.assert_array_equal(a[1], sc.sample_start(np.arange(8))[1])


def test_fig3_captures() -> None:
    out = _run(make("fig3"), np.arange(8))
    assert (out == CAPTURE).mean() >= 0.75
    assert not np.any(out == COLLISION)


def test_swarm4_threshold_blocked_at_2_through_at_3() -> None:
    """The calibrated behaviour (docs/calibration.md): through at ratio 3, blocked at ratio 2."""
    seeds = np.arange(100, 132)
    out3 = _run(make("swarm4", speed_ratio=3.0, nominal=True), seeds)
    out2 = _run(make("swarm4", speed_ratio=2.0, nominal=True), seeds)
    assert (out3 == CAPTURE).mean() >= 0.9
    assert (out2 == CAPTURE).mean() <= 0.1
    assert not np.any(out2 == COLLISION)  # a block, not a collision


def test_swarm4_nominal_start_shows_figs_4_and_5() -> None:
    """docs/fig4_swarm4.png and fig5_swarm4.png: on its nominal start the calibrated four-obstacle swarm lets
    navfn k = 2 through at speed ratio 3 and blocks it for the whole horizon at ratio 2 (the paper's finding)."""
    from navgame.game.rollout import rollout
    from navgame.sim import CAPTURE, TIMEOUT

    out = {}
    for ratio in (2.0, 3.0):
        sc = make("swarm4", nominal=True, jitter=0.0, speed_ratio=ratio)
        out[ratio] = rollout(sc, None, None, [0])
    assert out[3.0].outcome[0] == CAPTURE
    assert out[2.0].outcome[0] == TIMEOUT and out[2.0].t[0] == pytest.approx(60.0)
