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


def test_replanning_keeps_every_block_and_is_reproducible():
    """Re-planning only touches worlds forecast to be captured: every world blocked when planned once stays
    blocked, and the same seeds give the same episodes bit for bit."""
    sc = _scenario(ratio=2.83)
    once = rollout(sc, "navfn:k=2", "portfolio:members=cage+intercept,replan=0", SEEDS)
    again = [rollout(sc, "navfn:k=2", "portfolio:members=cage+intercept,replan=20", SEEDS) for _ in range(2)]
    assert np.all(again[0].outcome[once.outcome != CAPTURE] != CAPTURE)
    assert again[0].captures <= once.captures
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
    cap, score = adv.forecast(sim, 0, np.ones(len(SEEDS), bool))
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


def test_short_lookahead_counts_running_worlds_as_blocked():
    """With a look-ahead too short for any capture every forecast is a block, so every world plays the first
    member: the episodes are those of the first member alone."""
    sc = _scenario()
    adv = Portfolio(members="intercept+cage", replan=0, lookahead=3)
    ep = rollout(sc, "navfn:k=10", adv, SEEDS)
    alone = rollout(sc, "navfn:k=10", "intercept", SEEDS)
    assert np.all(adv.choice == 0) and adv.blocked.all()
    np.testing.assert_array_equal(ep.outcome, alone.outcome)
    np.testing.assert_array_equal(ep.t, alone.t)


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
