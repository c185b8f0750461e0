"""The navigation-function safety filter (``nfsafe``) and the navigation-function features of learned robots.

The filter's claim (navgame.policies.controllers.SafetyFilter): whatever the inner controller commands, the
filtered robot collides only where the navigation-function robot would. It is tested with the worst inner
controller there is, one that steers straight into the nearest obstacle, against the red team.
"""

from __future__ import annotations

import numpy as np
import pytest

from navgame.core.navfn import phi as nf_phi
from navgame.core.world import SphereWorld
from navgame.game.rollout import rollout
from navgame.game.scenarios import make
from navgame.policies import make_controller
from navgame.policies.controllers import ExternalController, SafetyFilter
from navgame.registry import RegistryError
from navgame.sim.observations import navfn_feature_dim, navfn_features


def kamikaze(sim):
    """Full speed at the nearest obstacle's center: collides in every episode unless something stops it."""
    s = sim.state
    d = s.obstacles - s.robot[:, None, :]
    gap = np.linalg.norm(d, axis=2) - np.asarray(sim.obstacle_radii)[None, :]
    v = d[np.arange(d.shape[0]), np.argmin(gap, axis=1)]
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v * np.asarray(sim.v_robot_max, np.float64)[:, None]


def constant(direction):
    """A constant velocity at full speed along ``direction``."""
    u = np.asarray(direction, np.float64) / np.linalg.norm(direction)
    return lambda sim: np.tile(u, (sim.state.robot.shape[0], 1)) * np.asarray(sim.v_robot_max)[:, None]


@pytest.mark.parametrize("adversary", ["intercept", "cage", "swarm:nu1=3,nu2=5", "random"])
@pytest.mark.parametrize("ratio", [1.0, 2.0])
def test_filter_stops_an_inner_controller_that_drives_into_obstacles(adversary, ratio):
    scen = make("swarm4", speed_ratio=ratio, horizon=400)
    seeds = np.arange(16)
    raw = rollout(scen, ExternalController(kamikaze, "kamikaze"), adversary, seeds)
    assert raw.collisions == len(seeds)  # the inner controller alone hits something every time
    safe = rollout(scen, SafetyFilter(ExternalController(kamikaze, "kamikaze")), adversary, seeds)
    assert safe.collisions == 0
    assert safe.min_clearance.min() > 0


def test_filter_passes_the_inner_velocity_outside_the_layer():
    """Far from every surface the robot moves by the inner velocity exactly: v dt along it."""
    scen = make("swarm4", speed_ratio=2.0)
    p = scen.params
    robot = np.array([[-0.5, 0.0]])
    obstacles = np.array([[[0.5, 0.5], [0.5, -0.5], [0.0, 0.6], [0.0, -0.6]]])
    target = np.array([[0.5, 0.0]])
    sims = []
    ep = rollout(
        scen,
        SafetyFilter(ExternalController(constant([0.0, 1.0]), "up"), layer=0.1),
        "static",
        [0],
        starts=(robot, obstacles, target),
        max_steps=1,
        on_step=lambda sim: sims.append(sim.state.robot.copy()),
    )
    assert ep.collisions == 0
    np.testing.assert_allclose(sims[-1][0], robot[0] + [0.0, p.v_robot_max * p.dt], atol=1e-12)


def test_filter_is_the_navigation_function_inside_half_the_layer():
    """At clearance below layer / 2 the filtered robot moves as navfn:k=10 does from the same state."""
    scen = make("swarm4", speed_ratio=2.0)
    robot = np.array([[0.0, 0.0]])
    obstacles = np.array([[[0.15, 0.0], [0.5, -0.5], [-0.5, 0.5], [-0.5, -0.5]]])  # surface 0.03 away
    target = np.array([[0.6, 0.2]])
    paths = {}
    for name, ctrl in [
        ("filtered", SafetyFilter(ExternalController(constant([1.0, 0.0]), "in"), layer=0.1, k=10)),
        ("navfn", make_controller("navfn:k=10")),
    ]:
        rec = []
        rollout(
            scen, ctrl, "static", [0], starts=(robot, obstacles, target), max_steps=1,
            on_step=lambda sim, rec=rec: rec.append(sim.state.robot.copy()),
        )  # fmt: skip
        paths[name] = rec[-1][0]
    assert np.linalg.norm(paths["filtered"] - robot[0]) > 0  # it moved
    np.testing.assert_allclose(paths["filtered"], paths["navfn"], atol=1e-12)
    # and not by the inner command (straight into the obstacle)
    assert paths["filtered"][0] < 0.15 - 0.12


def test_filter_specs_and_bad_options():
    f = SafetyFilter(ExternalController(kamikaze, "k"), layer=0.2, k=5)
    np.testing.assert_array_equal(f.params_array(), [5.0, np.inf, 0.2])
    assert f.spec() == "nfsafe:k,layer=0.2,k=5"
    with pytest.raises(RegistryError, match="runs in the kernel already"):
        make_controller("nfsafe:navfn")
    with pytest.raises(RegistryError, match="needs the controller to filter"):
        make_controller("nfsafe")
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="layer must be in"):
            SafetyFilter(ExternalController(kamikaze, "k"), layer=bad)


def test_navfn_features_are_phi_and_the_descent_direction():
    """Checked against the world API and a central finite difference of phi on the world scaled to rho0 = 1."""
    scen = make("fig4")
    p = scen.params
    robot, obstacles, target = scen.sample_start(np.arange(3))
    feats = []
    rollout(
        scen, "navfn:k=10", "static", np.arange(3), max_steps=1,
        on_step=lambda sim: feats.append(navfn_features(sim, 10.0)),
    )  # fmt: skip
    f = feats[0]
    assert f.shape == (3, navfn_feature_dim(p)) == (3, p.n + 1)
    for b in range(3):
        w = SphereWorld(
            1.0, obstacles[b] / p.rho0, np.asarray(p.obstacle_radii) / p.rho0, target[b] / p.rho0,
            p.target_radius / p.rho0, validate=False,
        )  # fmt: skip
        x = robot[b] / p.rho0
        assert f[b, 0] == pytest.approx(float(nf_phi(w, x, 10.0)), rel=1e-6)
        h = 1e-6
        g = np.array(
            [(nf_phi(w, x + h * e, 10.0) - nf_phi(w, x - h * e, 10.0)) / (2 * h) for e in np.eye(p.n)]
        )
        np.testing.assert_allclose(f[b, 1:], -g / np.linalg.norm(g), atol=1e-4)
