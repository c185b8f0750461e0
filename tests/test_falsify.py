"""The falsification search and the union of strategies (``redteam``).

Checked against independent rollouts: every certified block of ``falsify`` replays from its stored plan to the
same outcome in a fresh rollout (``replay``); the union blocks exactly the starts some member blocks when
played alone, and plays its first member exactly; per-world VecEnv resets keep the other worlds' plans."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navgame import registry
from navgame.bench.blocks import block_rows
from navgame.game import scenarios
from navgame.game.rollout import rollout
from navgame.policies import make_adversary, make_controller
from navgame.sim import CAPTURE

SEEDS = 777_000_000 + np.arange(6)


def _scenario(ratio: float):
    return scenarios.make("swarm4", speed_ratio=ratio, horizon=400)


def test_falsify_certified_blocks_replay(tmp_path):
    store = tmp_path / "blocks.jsonl"
    sc = _scenario(4.0)
    spec = f"falsify:samples=200,iters=1,population=50,elite=4,store={store}"
    adv = make_adversary(spec)
    ep = rollout(sc, "navfn:k=10", adv, SEEDS)
    recs = [json.loads(line) for line in store.read_text().splitlines()]
    assert recs == adv.records
    assert len(recs) == int(adv.certified.sum()) >= 1
    by_seed = {r["seed"]: r for r in recs}
    for b, seed in enumerate(SEEDS):
        if adv.certified[b]:  # a certified block is played, and is not captured
            assert ep.outcome[b] != CAPTURE
            assert (by_seed[int(seed)]["outcome"], by_seed[int(seed)]["steps"]) == (
                ep.outcome[b],
                ep.steps[b],
            )
    # replay the stored plans in a fresh rollout of only those starts
    cert = SEEDS[adv.certified]
    again = rollout(sc, "navfn:k=10", f"replay:file={store}", cert)
    np.testing.assert_array_equal(again.outcome, ep.outcome[adv.certified])
    np.testing.assert_array_equal(again.steps, ep.steps[adv.certified])
    np.testing.assert_array_equal(again.min_clearance, ep.min_clearance[adv.certified])


def test_falsify_is_deterministic_and_batch_independent():
    sc = _scenario(4.0)
    spec = "falsify:samples=100,iters=1,population=20,elite=4"
    whole = rollout(sc, "navfn:k=10", spec, SEEDS)
    part = rollout(sc, "navfn:k=10", spec, SEEDS[2:4])
    np.testing.assert_array_equal(part.outcome, whole.outcome[2:4])
    np.testing.assert_array_equal(part.t, whole.t[2:4])


def test_union_blocks_what_some_member_blocks():
    sc = _scenario(2.83)
    members = ["intercept", "cage", "cupguard"]
    alone = [rollout(sc, "navfn:k=10", m, SEEDS) for m in members]
    adv = make_adversary("union:members=" + "|".join(members))
    ep = rollout(sc, "navfn:k=10", adv, SEEDS)
    blocked = [a.outcome != CAPTURE for a in alone]
    np.testing.assert_array_equal(ep.outcome != CAPTURE, np.any(blocked, axis=0))
    first = np.where(np.any(blocked, axis=0), np.argmax(blocked, axis=0), -1)
    np.testing.assert_array_equal(adv.blocked_by, first)
    # the first member is forecast on the whole batch: where it blocks, the union plays it exactly
    sel = blocked[0]
    np.testing.assert_array_equal(ep.steps[sel], alone[0].steps[sel])
    np.testing.assert_array_equal(ep.min_clearance[sel], alone[0].min_clearance[sel])


def test_redteam_is_registered_and_listed():
    adv = make_adversary("redteam")
    assert adv.specs == ["portfolio_snare", "falsify"]
    assert "redteam" in registry.names("adversary")


@pytest.mark.parametrize(
    "spec, match",
    [
        ("falsify:iters=-1", "iters"),
        ("falsify:population=0", "population"),
        ("falsify:plan_time=0", "plan_time"),
        ("falsify:k=0.5", "k must be"),
        ("falsify:settle=nan", "settle"),
        ("union:members=", "members"),
        ("union:members=nosuch", "member"),
        ("replay", "file"),
        ("replay:file=/nonexistent/blocks.jsonl", "cannot read"),
    ],
)
def test_bad_specs_are_one_line_errors(spec, match):
    with pytest.raises((ValueError, registry.RegistryError), match=match) as exc:
        make_adversary(spec)
    assert "\n" not in str(exc.value)


def test_replay_rejects_corrupt_files_and_unknown_seeds(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"seed": 1}\n')
    with pytest.raises((ValueError, registry.RegistryError), match="line 1 is not a stored block"):
        make_adversary(f"replay:file={bad}")
    good = tmp_path / "good.jsonl"
    rec = {
        "controller": "navfn:k=10,gain=inf",
        "seed": 5,
        "v_robot_max": 0.3,
        "v_obstacle_max": 0.1,
        "velocity": [[0.0, 0.1]] * 4,
        "stop": [1.0] * 4,
    }
    good.write_text(json.dumps(rec) + "\n")
    with pytest.raises(ValueError, match="no block for seed 6"):
        rollout(_scenario(3.0), "navfn:k=10", f"replay:file={good}", [6])
    with pytest.raises(ValueError, match="it holds ratio [0-9.]+ against navfn:k=10,gain=inf"):
        rollout(_scenario(3.0), "navfn:k=2", f"replay:file={good}", [5])


def test_per_world_resets_keep_the_running_worlds_plans():
    """A VecEnv's per-world reset (navgame.sim.reset_hook: reset(sim, mask)) re-plans only the worlds it resets."""
    from navgame.sim import reset_hook

    sc = _scenario(4.0)
    sim = sc.make_sim(make_controller("navfn:k=10"))
    sim.reset(SEEDS[:3], *sc.sample_start(SEEDS[:3]))
    for spec in ("falsify:samples=200,iters=1,population=50,elite=4", "union:members=cage|intercept"):
        adv = make_adversary(spec)
        adv.reset(sim)
        before = np.asarray(adv.act(sim)).copy()
        reset_hook(adv, sim, np.array([True, False, False]))
        after = np.asarray(adv.act(sim))  # the same step: worlds 1, 2 keep their plans
        np.testing.assert_array_equal(after[1:], before[1:])
        assert np.abs(before[1:]).sum() > 0


def test_samples_below_elite_and_an_uncopyable_robot_are_handled():
    adv = make_adversary("falsify:samples=2,iters=1,population=5,elite=16")
    rollout(_scenario(4.0), "navfn:k=10", adv, SEEDS[:2])  # no IndexError: the elite is what there is
    for spec in ("falsify:samples=50,iters=0", "union:members=cage"):
        with pytest.raises(ValueError, match="cannot be copied") as exc:
            rollout(_scenario(1.0), "orca", spec, SEEDS[:2])
        assert "\n" not in str(exc.value)


def test_falsify_spec_rebuilds_an_equal_adversary():
    adv = make_adversary("falsify:plan_time=20.123456789,dt_look=0.0123456789,samples=10")
    again = make_adversary(adv.spec())
    assert again.spec() == adv.spec() and again.plan_time == adv.plan_time and again.dt_look == adv.dt_look


def test_block_rows_count_starts_per_adversary_and_union():
    def row(adv, e, outcome):
        return {"controller": "c", "scenario": "s", "speed_ratio": "2", "adversary": adv, "episode": str(e),
                "outcome": outcome}  # fmt: skip

    eps = [row("a", 0, "timeout"), row("a", 1, "capture"), row("a", 2, "collision"),
           row("b", 0, "timeout"), row("b", 1, "timeout"), row("b", 2, "capture")]  # fmt: skip
    got = {r[3]: r[4:] for r in block_rows(eps)}
    assert got == {"a": ["3", "2", "1", "3"], "b": ["3", "2", "1", "3"]}


def test_portfolio_snare_is_batch_independent():
    """Each world's episode depends only on its seed: the members plan only where they play (``act_in``), so
    the union may forecast the portfolio on any subset of worlds and get what it plays alone."""
    sc = _scenario(4.0)
    whole = rollout(sc, "navfn:k=10", "portfolio:members=cage+trap,replan=50", SEEDS)
    part = rollout(sc, "navfn:k=10", "portfolio:members=cage+trap,replan=50", SEEDS[[1, 4]])
    np.testing.assert_array_equal(part.outcome, whole.outcome[[1, 4]])
    np.testing.assert_array_equal(part.t, whole.t[[1, 4]])
    np.testing.assert_array_equal(part.min_clearance, whole.min_clearance[[1, 4]])
