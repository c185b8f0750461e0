"""The portfolio adversary (navgame.policies.portfolio): its forecast is the game itself, so its per-world
outcome is checked against each member played alone from the same starts (independent rollouts)."""

from __future__ import annotations

import numpy as np
import pytest

from navgame.game.rollout import rollout
from navgame.game.scenarios import make
from navgame.policies import make_adversary, make_controller
from navgame.policies.portfolio import Portfolio
from navgame.sim import CAPTURE

SEEDS = 4_000_000 + np.arange(12)  # not a bench start (777e6) nor a training start


def _scenario(ratio=4.0, horizon=300):
    return make("swarm4", speed_ratio=ratio, horizon=horizon)


def test_plan_once_blocks_exactly_the_worlds_some_member_blocks_alone():
    """replan=0: a world is blocked by the portfolio iff one of its members, played alone from the same start,
    blocks it; the member it plays there is the first one that does (and, where none does, one that
    captures latest)."""
    sc = _scenario()
    members = ["cage", "intercept", "cupguard"]
    alone = [rollout(sc, "navfn:k=10", m, SEEDS) for m in members]
    blocked_alone = np.array([ep.outcome != CAPTURE for ep in alone])  # (members, worlds)
    assert blocked_alone.any() and not blocked_alone.all(axis=0).all()  # the case discriminates
    adv = Portfolio(members="+".join(members), replan=0)
    ep = rollout(sc, "navfn:k=10", adv, SEEDS)
    np.testing.assert_array_equal(ep.outcome != CAPTURE, blocked_alone.any(axis=0))
    first = np.argmax(blocked_alone, axis=0)
    some = blocked_alone.any(axis=0)
    np.testing.assert_array_equal(adv.choice[some], first[some])
    t_alone = np.array([ep_.t for ep_ in alone])
    none = ~some
    np.testing.assert_array_equal(ep.t[none], t_alone[:, none].max(axis=0))
    # the played member's outcome is reproduced episode for episode (the forecast is the game)
    for j, e in enumerate(alone):
        sel = adv.choice == j
        np.testing.assert_array_equal(ep.outcome[sel], e.outcome[sel])
        np.testing.assert_array_equal(ep.t[sel], e.t[sel])


def test_replanning_keeps_every_block_finds_more_and_is_reproducible():
    """Re-planning only touches worlds forecast to be captured: every world blocked when planned once stays
    blocked, switching blocks more here, the final forecasts are the played outcomes, and the same seeds give
    the same episodes bit for bit."""
    sc = _scenario(ratio=2.83)
    once = rollout(sc, "navfn:k=2", "portfolio:members=cage+intercept,replan=0", SEEDS)
    advs = [Portfolio(members="cage+intercept", replan=20) for _ in range(2)]
    again = [rollout(sc, "navfn:k=2", a, SEEDS) for a in advs]
    assert np.all(again[0].outcome[once.outcome != CAPTURE] != CAPTURE)
    assert again[0].captures < once.captures
    np.testing.assert_array_equal(advs[0].blocked, again[0].outcome != CAPTURE)
    for f in ("outcome", "t", "min_clearance", "phi"):
        np.testing.assert_array_equal(getattr(again[0], f), getattr(again[1], f))


def test_forecast_leaves_the_game_untouched_and_predicts_it():
    """forecast() runs on a copy: the simulator's state and the member are unchanged after it, and its
    predicted captures are those of the game then played."""
    sc = _scenario()
    sim = sc.make_sim(make_controller("navfn:k=10"))
    sim.reset(SEEDS, *sc.sample_start(SEEDS))
    adv = Portfolio(members="cage", replan=0)
    adv.reset(sim)
    before = sim.state.robot.copy(), sim.state.obstacles.copy(), sim.state.steps.copy()
    cap, final, score = adv.forecast(sim, 0, np.ones(len(SEEDS), bool))
    assert final.all()  # to the horizon: every world ends
    np.testing.assert_array_equal(sim.state.robot, before[0])
    np.testing.assert_array_equal(sim.state.obstacles, before[1])
    np.testing.assert_array_equal(sim.state.steps, before[2])
    ep = rollout(sc, "navfn:k=10", "cage", SEEDS)
    np.testing.assert_array_equal(cap, ep.outcome == CAPTURE)
    np.testing.assert_allclose(score[cap], ep.t[cap])
    assert np.all(score[~cap] > sc.params.horizon * sc.params.dt)


@pytest.mark.parametrize(
    "spec, words",
    [
        ("portfolio:members=", "at least one strategy"),
        ("portfolio:members=cage+nosuch", "member 'nosuch'"),
        ("portfolio:members=cage+portfolio", "cannot contain itself"),
        ("portfolio:replan=-1", "replan must be an integer >= 0"),
        ("portfolio:lookahead=2.5", "lookahead must be an integer >= 0"),
        ("portfolio:replan=inf", "replan must be an integer >= 0"),
        ("portfolio:lookahead=nan", "lookahead must be an integer >= 0"),
        ("portfolio:replan=True", "replan must be an integer >= 0"),
        ("portfolio:members=cage+ppo:no/such/model.zip", "member 'ppo:no/such/model.zip'"),
    ],
)
def test_bad_options_are_one_line_errors(spec, words):
    with pytest.raises(ValueError, match=words) as exc:
        make_adversary(spec)
    assert "\n" not in str(exc.value)


def test_spec_round_trips():
    adv = make_adversary("portfolio:members=cage+intercept,replan=50,lookahead=200")
    again = make_adversary(adv.spec())
    assert (again.members, again.replan, again.lookahead) == ("cage+intercept", 50, 200)


def test_short_lookahead_plays_the_member_that_leaves_the_robot_farthest():
    """A look-ahead too short for any capture ends every forecast with the world running: no forecast is a
    block, every member is tried, and each world plays the one that leaves its robot farthest from the target
    after the look-ahead (first on ties), as each member played alone for those steps shows."""
    sc = _scenario()
    members = ["intercept", "cage", "cupguard"]
    alone = [rollout(sc, "navfn:k=10", m, SEEDS, max_steps=3) for m in members]
    dist = []
    for m in members:
        sim = sc.make_sim(make_controller("navfn:k=10"))
        sim.reset(SEEDS, *sc.sample_start(SEEDS))
        a = make_adversary(m)
        a.reset(sim)
        for _ in range(3):
            sim.step(a.act(sim))
        dist.append(np.linalg.norm(sim.state.robot - sim.state.target, axis=-1))
    assert all(len(e) == len(SEEDS) for e in alone)
    adv = Portfolio(members="+".join(members), replan=0, lookahead=3)
    sim = sc.make_sim(make_controller("navfn:k=10"))
    sim.reset(SEEDS, *sc.sample_start(SEEDS))
    adv.reset(sim)
    adv.act(sim)
    np.testing.assert_array_equal(adv.choice, np.argmax(np.array(dist), axis=0))
    assert not adv.blocked.any()


def test_unsupported_robots_are_one_line_errors():
    """A controller that cannot be copied (ORCA's RVO2 simulators) and the RL robot, whose velocity comes from
    the agent, cannot be forecast: a one-line error, not a traceback or a robot that stands still."""
    from navgame.envs.vec import RobotVecEnv

    with pytest.raises(ValueError, match="cannot be copied") as exc:
        rollout(_scenario(), "orca", "portfolio:members=cage,replan=0", SEEDS[:2])
    assert "\n" not in str(exc.value)
    env = RobotVecEnv("swarm4", n_worlds=2, adversary="portfolio:members=cage,replan=0")
    env.reset()
    with pytest.raises(ValueError, match="cannot be simulated ahead"):
        env.step(np.zeros((2, 2), np.float32))


def test_trap_keeps_running_worlds_through_a_per_world_reset():
    """The trap (a portfolio member) keeps its per-world state in batch-first arrays: restarting world 0 the
    way a VecEnv does (reset_worlds, then reset_hook on the adversary) leaves the other worlds' episodes bit for
    bit as without the restart, and a second call at the same step plays the same velocities."""
    from navgame.policies.trap import Trap
    from navgame.sim import reset_hook

    sc = _scenario()
    seeds = SEEDS[:3]
    runs = []
    for restart in (False, True):
        sim = sc.make_sim(make_controller("navfn:k=10"))
        sim.reset(seeds, *sc.sample_start(seeds))
        trap = Trap(horizon=1.0)
        trap.reset(sim)
        traj = []
        for step in range(16):
            if restart and step == 6:
                new = np.array([9_000_000])
                sim.reset_worlds([0], new, *sc.sample_start(new))
                mask = np.array([True, False, False])
                reset_hook(trap, sim, mask)
            v = trap.act(sim)
            np.testing.assert_array_equal(v, trap.act(sim))  # called twice: the same plan
            sim.step(v)
            traj.append(sim.state.robot.copy())
        runs.append(np.array(traj))
    np.testing.assert_array_equal(runs[0][:, 1:], runs[1][:, 1:])
    assert not np.array_equal(runs[0][:, 0], runs[1][:, 0])


def _nudge(obs):
    """A fixed 'policy' for residual tests: a correction that depends on the observation (in [-1, 1])."""
    return np.tanh(3.0 * obs[:, 2:4]) * np.array([1.0, -1.0])


def test_a_residual_on_the_portfolio_forecasts_what_it_plays():
    """A residual adversary on the portfolio: its forecasts play each member with the residual on top, so a world
    is blocked iff one of the members, with the same residual on top and played alone, blocks it."""
    from navgame.policies.learned import PolicyAdversary

    sc = _scenario()
    members = ["cage", "intercept", "cupguard"]
    alone = [
        rollout(sc, "navfn:k=10", PolicyAdversary(_nudge, base=m, residual_scale=0.5), SEEDS) for m in members
    ]
    blocked_alone = np.array([ep.outcome != CAPTURE for ep in alone])
    pf = Portfolio(members="+".join(members), replan=0)
    adv = PolicyAdversary(_nudge, base=pf, residual_scale=0.5)
    ep = rollout(sc, "navfn:k=10", adv, SEEDS)
    np.testing.assert_array_equal(pf.blocked, ep.outcome != CAPTURE)  # the forecast is the game
    np.testing.assert_array_equal(ep.outcome != CAPTURE, blocked_alone.any(axis=0))


def test_a_gated_residual_plays_the_portfolio_alone_where_it_blocks():
    """A gated residual on the portfolio: in every world some member blocks when played alone (independent
    rollouts), the episode is that of the plain portfolio, bit for bit; in the worlds no member blocks, the
    correction acts (the obstacles' velocities are the chosen member's plus the correction)."""
    from navgame.policies.adversaries import clip_norm
    from navgame.policies.learned import PolicyAdversary

    sc = _scenario()
    members = ["cage", "intercept", "cupguard"]
    alone = [rollout(sc, "navfn:k=10", m, SEEDS) for m in members]
    some = np.array([ep.outcome != CAPTURE for ep in alone]).any(axis=0)
    assert some.any() and not some.all()  # the case discriminates
    spec = "portfolio:members=" + "+".join(members) + ",replan=0"
    plain = rollout(sc, "navfn:k=10", spec, SEEDS)
    pf = Portfolio(members="+".join(members), replan=0)
    adv = PolicyAdversary(_nudge, base=pf, residual_scale=0.5, gate=True)
    assert pf.play_as is None  # its forecasts play the members alone
    first_v: list[np.ndarray] = []
    ep = rollout(
        sc, "navfn:k=10", adv, SEEDS, on_step=lambda sim: first_v.append(sim.state.obstacle_velocity.copy())
    )
    np.testing.assert_array_equal(pf.blocked, some)
    for f in ("outcome", "t", "min_clearance"):
        np.testing.assert_array_equal(getattr(ep, f)[some], getattr(plain, f)[some])
    assert np.any(ep.t[~some] != plain.t[~some])  # the correction changed the failed worlds' games
    # the first step, checked by hand: in a failed world the chosen member's velocity plus half the cap times
    # the correction, norm capped; in a blocked world the member's own velocity
    from navgame.policies.learned import residual_features
    from navgame.sim.observations import obstacle_observations

    sim = sc.make_sim()
    sim.reset(SEEDS, *sc.sample_start(SEEDS))
    cap = sim.v_obstacle_max[:, None, None]
    for b in (int(np.flatnonzero(~some)[0]), int(np.flatnonzero(some)[0])):
        member = make_adversary(members[int(pf.choice[b])])
        member.reset(sim)
        v = np.asarray(member.act(sim), np.float64)
        obs = np.concatenate([obstacle_observations(sim), residual_features(v, sim)], axis=-1)
        a = _nudge(obs[b])
        want = (
            clip_norm(clip_norm(v, cap) + 0.5 * a[None] * cap, cap)[b]
            if not some[b]
            else clip_norm(v, cap)[b]
        )
        np.testing.assert_allclose(first_v[1][b], want, rtol=1e-12, atol=1e-15)  # [0]: after the reset
