"""Behaviour tests of the red team's scripted strategies (navgame.policies.redteam) on tiny cases, checked
against geometry computed here, not outcome numbers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from navgame import registry
from navgame.game.scenarios import make  # noqa: E402
from navgame.policies import formations as F
from navgame.policies import (
    make_adversary,
    make_controller,  # noqa: E402
)
from navgame.policies import redteam as RT
from navgame.policies.lookahead import lookahead_score
from navgame.policies.trap import Trap
from navgame.sim import CAPTURE


def _sim(name="swarm4", ratios=(1.0,), E=3, base=0, ctrl="navfn:k=10"):
    sc = make("random", m=4) if name == "random" else make(name)
    sc = dataclasses.replace(sc, params=sc.params.replace(v_robot_max=0.3, v_obstacle_max=0.3 / min(ratios)))
    sim = sc.make_sim(make_controller(ctrl))
    seeds = np.tile(base * 1_000_000 + np.arange(E), len(ratios))
    sim.reset(seeds, *sc.sample_start(seeds))
    sim.set_speed_caps(np.arange(len(seeds)), v_obstacle_max=np.repeat(0.3 / np.asarray(ratios), E))
    return sim


def _angle(a, b):
    return np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], (a * b).sum(-1))


def test_interceptor_full_speed_per_world_cap():
    sim = _sim(ratios=(1.0, 2.0, 4.0), E=2)
    v = F.Interceptor().act(sim)
    np.testing.assert_allclose(
        np.linalg.norm(v, axis=-1), np.repeat(sim.v_obstacle_max[:, None], 4, 1), rtol=1e-9
    )


def test_interceptor_heading_leads_robot_motion():
    sim = _sim(E=1)
    s = sim.state
    s.robot_velocity[:] = [[0.3, 0.0]]  # robot moving to +x
    chase = F.Interceptor(lead=0.0).act(sim)
    lead = F.Interceptor(lead=1.0).act(sim)
    # lead=0 is the plain chaser: straight at the robot
    u = s.robot[:, None, :] - s.obstacles
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    np.testing.assert_allclose(chase / np.linalg.norm(chase, axis=-1, keepdims=True), u, atol=1e-12)
    # with lead the heading is turned towards the robot's motion: its x component grows for every obstacle
    assert np.all(lead[..., 0] / np.linalg.norm(lead, axis=-1) > u[..., 0])
    # and the lead grows with the parameter
    more = F.Interceptor(lead=2.0, tmax=10).act(sim)
    assert np.all(more[..., 0] >= lead[..., 0] - 1e-12)


def test_interceptor_no_lead_when_robot_still():
    sim = _sim(E=1)
    sim.state.robot_velocity[:] = 0.0
    np.testing.assert_allclose(F.Interceptor(lead=1.0).act(sim), F.Interceptor(lead=0.0).act(sim))


@pytest.mark.parametrize("spec", ["hugguard", "cupguard", "wideguard"])
def test_guard_slots_geometry(spec):
    sim = _sim(E=2)
    g = make_adversary(spec)
    s, p = sim.state, sim.params
    slots, w = g.slots(sim)
    ro = max(p.obstacle_radii)
    R0 = p.target_radius + ro + p.separation + g.ring_margin * p.rho0
    np.testing.assert_allclose(np.linalg.norm(slots - s.target[:, None], axis=-1), R0, rtol=1e-12)
    # the first (most important) slot is on the robot's predicted bearing
    rel = s.robot + g.lead * s.robot_velocity - s.target
    np.testing.assert_allclose(_angle(slots[:, 0] - s.target, rel), 0.0, atol=1e-12)
    # neighbouring slots leave at least the separation between obstacles
    d = np.linalg.norm(slots[:, 1] - slots[:, 0], axis=-1)
    assert np.all(d >= 2 * ro + p.separation - 1e-12)
    assert w[0] == w.max()


def test_guard_arc_follows_robot_bearing():
    sim = _sim(E=1)
    g = F.HugGuard(lead=0.0)
    s = sim.state
    before = g.slots(sim)[0][:, 0].copy()
    s.robot[:] = s.target + np.array([[0.5, 0.0]])  # robot moves to the target's right
    after = g.slots(sim)[0][:, 0]
    assert after[0, 0] > s.target[0, 0] and abs(after[0, 1] - s.target[0, 1]) < 1e-12
    assert not np.allclose(before, after)


def test_route_turns_round_the_target():
    sim = _sim(E=1)
    s, p = sim.state, sim.params
    # put obstacle 0 on the far side of the target, its slot (robot below) is on the near side
    s.obstacles[0, 0] = s.target[0] + np.array([0.0, 0.3])
    ro = max(p.obstacle_radii)
    clear = p.target_radius + ro + 2 * p.separation
    routed = F.HugGuard(route=True).refs(sim)
    straight = F.HugGuard(route=False).refs(sim)
    rel_r = routed[0] - s.target[0]
    # straight: the slot below the target; routed: a waypoint at the clear radius, at most 0.6 rad round
    assert straight[0, :, 1].min() < s.target[0, 1]
    j = int(np.argmin(np.linalg.norm(routed[0] - s.obstacles[0, 0], axis=-1)))
    assert np.linalg.norm(rel_r[j]) >= clear - 1e-9
    assert abs(_angle(s.obstacles[0, 0] - s.target[0], routed[0, j] - s.target[0])) <= 0.6 + 1e-9


def test_priority_weights_the_central_slot():
    """A dominant central weight hands the central slot to the nearest obstacle; priority 3 weights the
    centre 8x the first flanks."""
    sim = _sim(E=2)
    s = sim.state
    slots, w = make_adversary("cupguard").slots(sim)
    np.testing.assert_allclose(w, [1.0, 1 / 8, 1 / 8, 1 / 27])
    ref = F.assign_slots(s.obstacles, slots, np.array([1e6, 1.0, 1.0, 1.0]))
    nearest = np.argmin(np.linalg.norm(s.obstacles - slots[:, :1], axis=-1), axis=1)
    np.testing.assert_allclose(ref[np.arange(2), nearest], slots[:, 0])


def test_cupguard_defaults_are_documented_roles():
    g = make_adversary("cupguard")
    assert type(g) is F.HugGuard and g.priority == 3.0 and g.route is False and g.name == "cupguard"
    assert g.spec() == "cupguard" and make_adversary("cupguard:lead=0.3").lead == 0.3
    assert F.HugGuard().route is True and make_adversary("wideguard").ring_margin == 0.08
    # the old name builds the same strategy
    assert vars(make_adversary("guard")) | {"name": "wideguard"} == vars(make_adversary("wideguard"))
    assert dict((n, d) for n, d, _ in registry.options_of(RT.PRESETS["cupguard"]))["priority"] == 3.0


ALL_STRATEGIES = tuple(RT.STRATEGIES.values())
"""Every registered scripted red-team strategy: its class or preset (both build with defaults by calling)."""


@pytest.mark.parametrize("cls", ALL_STRATEGIES, ids=list(RT.STRATEGIES))
def test_batch_independent_and_deterministic(cls):
    sim = _sim(E=4)
    a = cls().act(sim)
    sub = _sim(E=4)
    b = cls().act(sub)
    np.testing.assert_array_equal(a, b)
    one = _sim(E=1)
    np.testing.assert_allclose(cls().act(one)[0], a[0], atol=1e-12)


@pytest.mark.parametrize("name", ["swarm4", "fig4", "random"])
def test_runs_a_few_steps(name):
    sim = _sim(name, ratios=(1.0, 3.0), E=2)
    for cls in ALL_STRATEGIES:
        adv = cls()
        adv.reset(sim)
        for _ in range(3):
            v = adv.act(sim)
            assert v.shape == sim.state.obstacles.shape and np.all(np.isfinite(v))
            sim.step(v)


def _cup_geometry(sim, slots, C, R):
    p = sim.params
    ro = np.asarray(p.obstacle_radii).max()
    # every slot R from C; the central three (k = 0, +1, -1) no closer than 2 r_o + separation
    np.testing.assert_allclose(np.linalg.norm(slots - C[:, None, :], axis=-1), R, rtol=1e-9)
    c3 = slots[:, :3]
    d = np.linalg.norm(c3[:, :, None] - c3[:, None, :], axis=-1) + 1e9 * np.eye(3)
    assert d.min() >= 2 * ro + p.separation - 1e-9


def test_shieldcup_centre_on_guarding_ray_and_cup_faces_robot():
    sim = _sim(ratios=(1.0, 2.0, 4.0), E=2)
    s, p = sim.state, sim.params
    g = F.ShieldCup(lead=0.0)
    slots, w = g.slots(sim)
    ro = np.asarray(p.obstacle_radii).max()
    R = ro + g.clear * p.rho0
    # central slot (k = 0) lies on the target->robot ray, C is R further towards the robot
    rel = s.robot - s.target
    u = rel / np.linalg.norm(rel, axis=-1, keepdims=True)
    c0 = slots[:, 0] - s.target
    np.testing.assert_allclose(np.abs(_angle(c0, u)), 0.0, atol=1e-9)
    C = slots[:, 0] + R * u
    _cup_geometry(sim, slots, C, R)
    # rho = |C - T| shrinks with the ratio (guarding distance alpha d_T / r), never below the clear radius
    rho = np.linalg.norm(C - s.target, axis=-1)
    dT = np.linalg.norm(rel, axis=-1)
    rmin = R + p.target_radius + ro + p.separation + g.ring_margin * p.rho0
    want = np.clip(g.alpha * dT * sim.v_obstacle_max / sim.v_robot_max, rmin, np.maximum(dT - g.s_min, rmin))
    np.testing.assert_allclose(rho, want, rtol=1e-9)
    # the cup: central slot straight beyond C (target side), flanks (k = +1, -1) symmetric about the axis ...
    ax = ((slots - C[:, None, :]) * u[:, None, :]).sum(-1)
    np.testing.assert_allclose(ax[:, 0], -R, rtol=1e-9)
    np.testing.assert_allclose(ax[:, 1], ax[:, 2], atol=1e-12)
    assert np.all(ax[:, 1] < R / 2)
    # ... and at the default clearance the 4th slot (k = +2) wraps round past the k = -1 flank to C's robot
    # side: a plug in the cup's mouth (documented; the simulator's separation parks it beside the flank)
    assert np.all(ax[:, 3] > ax[:, 2]) and np.all(ax[:, 3] > 0.5 * R)
    # the central slot keeps off the target
    assert np.all(np.linalg.norm(c0, axis=-1) >= p.target_radius + ro + p.separation - 1e-9)
    assert w[0] == 1.0 and np.all(w[1:] < 1.0)


def test_pocket_centre_on_robot_target_segment():
    sim = _sim(E=3)
    s, p = sim.state, sim.params
    g = F.Pocket()
    slots, _ = g.slots(sim)
    ro = np.asarray(p.obstacle_radii).max()
    R = ro + g.clear * p.rho0
    u = s.target - s.robot
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    C = slots[:, 0] - R * u  # central slot straight beyond C
    np.testing.assert_allclose(_angle(C - s.robot, u), 0.0, atol=1e-9)
    assert np.all(np.linalg.norm(C - s.robot, axis=-1) >= g.s_min * p.rho0 - 1e-9)
    _cup_geometry(sim, slots, C, R)


def test_ratio_switch_picks_per_world():
    sim = _sim(ratios=(1.0, 2.0, 4.0, 8.0), E=2)
    sw = RT.RatioSwitch(low="shieldcup", high="intercept", threshold=3.0)
    sw.reset(sim)
    v = sw.act(sim)
    lo, hi = F.ShieldCup().act(sim), F.Interceptor().act(sim)
    r = sim.v_robot_max / sim.v_obstacle_max
    np.testing.assert_allclose(v[r <= 3.0], lo[r <= 3.0])
    np.testing.assert_allclose(v[r > 3.0], hi[r > 3.0])
    # nested option strings: ':' written '~', ',' written '/'
    sw2 = RT.RatioSwitch(low="shieldcup~alpha=0.5/clear=0.02", high="hugguard~lead=0")
    a = sw2._advs()
    assert a[0].alpha == 0.5 and a[0].clear == 0.02 and a[1].lead == 0.0


@pytest.mark.parametrize("name", ["swarm4", "fig4"])
def test_cage_ring_evenly_spaced_round_centre_on_ray(name):
    sim = _sim(name, ratios=(1.5, 3.0), E=2)
    s, p = sim.state, sim.params
    g = F.Cage(lead=0.0)
    slots, _ = g.slots(sim)
    ro = np.asarray(p.obstacle_radii).max()
    chord = 2 * ro + p.separation + g.gap_margin * p.rho0
    R = chord / (2 * np.sin(np.pi / p.m))
    C = slots.mean(1)  # evenly spaced: the ring's centroid is its centre
    np.testing.assert_allclose(np.linalg.norm(slots - C[:, None, :], axis=-1), R, rtol=1e-9)
    # neighbours exactly the chord apart (the tightest ring), none closer
    d = np.linalg.norm(slots[:, :, None] - slots[:, None, :], axis=-1) + 1e9 * np.eye(p.m)
    np.testing.assert_allclose(d.min(axis=(1, 2)), chord, rtol=1e-9)
    # centre on the target->robot ray; slot 0 straight beyond it towards the target
    u = s.robot - s.target
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    np.testing.assert_allclose(_angle(C - s.target, u), 0.0, atol=1e-9)
    np.testing.assert_allclose(slots[:, 0], C - R * u, atol=1e-12)
    # and slot 0 keeps off the target sphere
    assert np.all(np.linalg.norm(slots[:, 0] - s.target, axis=-1) >= p.target_radius + ro + p.separation)


def test_new_variants_defaults_and_registry():
    from navgame.policies import make_adversary

    w = make_adversary("widecup")
    assert w.gap_margin == 0.08 and w.priority == 3.0 and w.route is False
    assert make_adversary("leadcup").lead == 0.55 and F.Cage().alpha == 0.8
    for name, target in RT.STRATEGIES.items():
        a = make_adversary(name)
        assert type(a) is getattr(target, "base", target) and a.name == name
    assert make_adversary("cage:alpha=0.5").alpha == 0.5


# ----------------------------------------------------------------------------- trap (white-box MPC)


def test_trap_defaults_registry_and_robot_k():
    from navgame.policies import make_adversary

    t = make_adversary("trap")
    assert type(t) is Trap and t.k == 0 and t.horizon == 3.0 and t.replan == 4
    assert [type(a) for a in t._prior_advs] == [F.Interceptor, F.Cage]
    # k = 0: the modelled robot's k is the simulator's navfn controller's; an explicit k wins
    assert t.robot_k(_sim(E=1, ctrl="navfn:k=2")) == 2.0
    assert make_adversary("trap:k=7").robot_k(_sim(E=1, ctrl="navfn:k=2")) == 7.0
    assert make_adversary("trap:priors=intercept+cupguard+swarm")._prior_advs[1].name == "cupguard"


@pytest.mark.parametrize(
    "opts",
    ["k=0.5", "k=inf", "horizon=0", "dt_look=5", "replan=0", "replan=1.5", "n_dirs=0", "sweeps=-1", "wd=-1"],
)
def test_trap_rejects_bad_options_in_one_line(opts):
    from navgame.policies import make_adversary

    with pytest.raises(ValueError, match=r"trap: ") as e:
        make_adversary(f"trap:{opts}")
    assert "\n" not in str(e.value)


def test_trap_model_matches_the_simulator_unobstructed():
    """With the obstacles standing still the look-ahead's capture time is the simulator's (within a few steps)."""
    sim = _sim(E=1)
    s, p = sim.state, sim.params
    s.obstacles[0] = [[-0.6, 0.5], [0.6, 0.5], [-0.6, -0.3], [0.6, -0.3]]  # out of the robot's way
    s.robot[0], s.target[0] = [0.0, -0.7], [0.0, 0.6]
    args = (np.empty((4, 2)), np.empty(2), np.empty((1, 2)), np.empty(2))
    orad = np.asarray(p.obstacle_radii, float)
    t_model = lookahead_score(
        s.robot[0], s.obstacles[0], np.zeros((4, 2)), np.full(4, 10.0), s.target[0], orad, p.target_radius,
        10.0, 0.3, 10.0, p.dt, p.separation, 1.0, *args,
    )  # fmt: skip
    steps = 0
    while not sim.done[0]:
        sim.step(np.zeros((1, 4, 2)))
        steps += 1
    assert sim.state.outcome[0] == CAPTURE
    assert abs(t_model - steps * p.dt) <= 3 * p.dt
    assert t_model < 10.0  # captured in the look-ahead


def test_trap_speed_caps_and_plan_held_between_replans():
    sim = _sim(ratios=(2.0, 4.0, 8.0), E=2)
    t = Trap()
    t.reset(sim)
    v = t.act(sim)
    assert np.all(np.linalg.norm(v, axis=-1) <= sim.v_obstacle_max[:, None] * (1 + 1e-9))
    # between replans the plan is held
    sim.step(v)
    np.testing.assert_array_equal(t.act(sim), v)


def test_trap_blocks_more_than_intercept_on_fixed_starts():
    """Over the first 200 steps (10 s, ~2 unobstructed crossings) at ratio 4 the trap's robots end farther from
    the target, on average, than intercept's, from the same starts (the robot captures less and later)."""
    dist = {}
    for name in ("intercept", "trap"):
        sim = _sim(ratios=(4.0,), E=6, base=7)
        adv = Trap() if name == "trap" else F.Interceptor()
        adv.reset(sim)
        for _ in range(200):
            sim.step(adv.act(sim))
        s = sim.state
        d = np.linalg.norm(s.robot - s.target, axis=-1) - sim.params.target_radius
        dist[name] = np.where(s.outcome == CAPTURE, 0.0, d)
    assert dist["trap"].mean() > dist["intercept"].mean() + 0.1


def _cup_start(shift):
    """A three-obstacle cup (gaps 0.021, opening towards the robot) 0.4 rho0 ahead of the robot on its line
    to the target, its left flank moved ``shift`` outwards; the fourth obstacle out of the way."""
    ro, R, y0 = 0.12, 0.17, -0.35
    dth = 2 * np.arcsin((2 * ro + 0.021) / (2 * R))
    cup = [[R * np.cos(np.pi / 2 + a), y0 + R * np.sin(np.pi / 2 + a)] for a in (-dth, 0.0, dth)]
    obst = np.array(cup + [[0.65, -0.2]])
    u = obst[0] - [0.0, y0]
    obst[0] += shift * u / np.linalg.norm(u)
    return np.array([[0.0, -0.75]]), obst[None], np.array([[0.0, 0.6]])


def test_snare_builds_and_holds_a_static_trap_at_ratio_4():
    """From an open cup that the robot (navfn k = 10) passes when the obstacles stand still, the snare at
    ratio 4 brings it to rest short of the target and keeps it there: over the last 2 s of 15 the robot moves
    less than 0.05 rho0 (it would cover 0.6 at full speed), well away from the target; speed caps kept."""
    from navgame.game.rollout import rollout

    sc = make("swarm4", speed_ratio=4.0, horizon=300)
    start = _cup_start(0.15)
    assert rollout(sc, "navfn:k=10", "static", [0], starts=start).outcome[0] == CAPTURE  # the pocket is open
    traj, vmax = [], []

    def rec(sim):
        traj.append(sim.state.robot[0].copy())
        vmax.append(np.linalg.norm(sim.state.obstacle_velocity[0], axis=-1).max() / sim.v_obstacle_max[0])

    ep = rollout(sc, "navfn:k=10", "snare", [0], starts=start, on_step=rec)
    assert ep.outcome[0] != CAPTURE
    traj = np.asarray(traj)
    assert np.linalg.norm(traj[-1] - traj[-41]) < 0.05
    assert np.linalg.norm(traj[-1] - start[2][0]) > 0.5
    assert max(vmax) <= 1 + 1e-6


def test_snare_defaults_registry_and_trap_unchanged():
    from navgame.policies import make_adversary

    a = make_adversary("snare")
    assert type(a) is Trap and a.name == "snare" and a.spec() == "snare"
    assert (a.horizon, a.settle, a.stops, a.arrive) == (5.0, 2.0, "1+0.5+0.25", True)
    t = make_adversary("trap")
    assert (t.settle, t.stops, t.arrive) == (0.0, "1", False)  # the trap's plans: moving throughout
    with pytest.raises(ValueError, match=r"snare: stops"):
        make_adversary("snare:stops=0+1")
    with pytest.raises(ValueError, match=r"trap: settle"):
        make_adversary("trap:settle=-1")


def test_trap_score_stop_times_park_the_obstacles():
    """In the look-ahead an obstacle moves only for its stop time: moving for 0 s is standing still, and
    moving for the whole horizon is the constant-velocity plan (the trap's)."""
    sim = _sim(E=1)
    s, p = sim.state, sim.params
    orad = np.asarray(p.obstacle_radii, float)
    vel = np.tile([0.0, -0.075], (4, 1))  # every obstacle towards the robot at ratio 4

    def score(v, stop, T=4.0):
        args = (np.empty((4, 2)), np.empty(2), np.empty((1, 2)), np.empty(2))
        return lookahead_score(
            s.robot[0], s.obstacles[0], v, stop, s.target[0], orad, p.target_radius, 10.0, 0.3, T, p.dt,
            p.separation, 1.0, *args,
        )  # fmt: skip

    assert score(vel, np.zeros(4)) == score(np.zeros((4, 2)), np.full(4, 4.0))
    assert score(vel, np.full(4, 4.0)) == score(vel, np.full(4, 1e9))


def test_slot_assignment_is_the_cheapest_permutation() -> None:
    """The formations' slot assignment (compiled) picks, per world, the permutation of least weighted cost
    sum_j w_j |obstacle_perm(j) - slot_j|^power: checked against brute force in plain
    Python over every permutation, for 1-5 obstacles, powers 1, 1.5 and 2, and slots that coincide with the
    obstacles (ties)."""
    import itertools
    import math

    rng = np.random.default_rng(3)
    for trial in range(60):
        m, B = int(rng.integers(1, 6)), int(rng.integers(1, 9))
        pos = rng.normal(size=(B, m, 2))
        ref = pos[:, rng.permutation(m)].copy() if trial % 3 == 0 else rng.normal(size=(B, m, 2))
        w = rng.uniform(0.1, 3.0, m)
        for power in (1.0, 1.5, 2.0):
            got = F._best_assignment(pos, ref, w, power)  # noqa: SLF001 - the function under test
            for b in range(B):
                costs = [
                    (sum(w[j] * math.dist(pos[b, p[j]], ref[b, j]) ** power for j in range(m)), p)
                    for p in itertools.permutations(range(m))
                ]
                best = min(c for c, _ in costs)
                # the chosen permutation is a cheapest one (to rounding)
                chosen = next(c for c, p in costs if list(p) == list(got[b]))
                assert chosen <= best * (1 + 1e-12) + 1e-300
