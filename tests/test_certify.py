"""Tests of navgame.certify: Tables 1-2 of the paper, the provable k of a world, the empirical check."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from navgame.certify import (
    Certificate,
    certify,
    default_k_values,
    empirical_k,
    eps_upper_bounds,
    expected_index_sum,
    grad_L,
    hess_L,
    k_lower_bounds,
    provable_k,
)
from navgame.cli.certify import add_arguments, run
from navgame.core.navfn import evaluate, hess_log_phihat
from navgame.core.world import SphereWorld
from navgame.viz.certificate import plot_certificate

# the world of the task brief: two obstacles on the horizontal diameter, target above
TWO = SphereWorld(1.0, [[0.5, 0.0], [-0.5, 0.0]], [0.2, 0.2], [0.0, 0.6], 0.1)
# a "wall" of two obstacles with a narrow gap between the lower region and the target: at k = 1 and 2
# phi has a local minimum behind the wall
WALL = SphereWorld(1.0, [[-0.25, 0.0], [0.25, 0.0]], [0.2, 0.2], [0.0, 0.5], 0.1)
# three obstacles in a row: the spurious minimum disappears at k = 2, comes back at k = 4, gone from k = 6
ROW = SphereWorld(1.0, [[-0.22, 0.0], [0.22, 0.0], [0.0, 0.4]], [0.2, 0.2, 0.1], [0.0, 0.7], 0.1)


# ----------------------------------------------------------------------------- Table 1 by hand


def test_table1_prop4_hand_computed_m2() -> None:
    # rho0 = 1, m = 2, r_T = 0.1, delta = 0.1: a = rho0 - delta = 0.9, c = 2 rho0 - r_T - delta = 1.8
    numer = 2 * 0.1**4 * 0.9 * ((0.2 / 1.8) ** 2 + 1)  # 1.8222e-4
    bracket = 0.9 + 1 * 1 + 2 * 2 / 0.9 + 1  # a + (m-1) + m(m^2-2m+2)/a + (m-1)^2 = 7.3444
    denom = 6 * 2 * 0.9 * 1.8**5 / 0.2 + 32 * 2 * 0.9**5 / 0.01 + 2 * 1.8**4 * 0.9 * bracket
    assert denom == pytest.approx(1020.36672 + 3779.136 + 138.778272, rel=1e-12)
    b = eps_upper_bounds(1.0, 2, 0.1, 0.1, 0.5)
    assert b["prop4"] == pytest.approx(numer / denom, rel=1e-12)
    assert b["prop4"] == pytest.approx(3.689992985766e-08, rel=1e-10)


def test_table1_prop4_hand_computed_m3() -> None:
    # rho0 = 2, m = 3, r_T = 0.25, delta = 0.5: a = 1.5, c = 3.25
    numer = 2 * 0.5**4 * 1.5**2 * ((0.75 / 3.25) ** 2 + 1)
    bracket = 1.5**2 + 2 * 1.5 + 3 * 5 * 1.0 + 4  # = 24.25
    denom = 6 * 3 * 1.5**2 * 3.25**5 / 0.75 + 32 * 3 * 1.5**5 / 0.25 + 2 * 3.25**4 * 1.5**2 * bracket
    b = eps_upper_bounds(2.0, 3, 0.25, 0.5, 0.3)
    assert b["prop4"] == pytest.approx(numer / denom, rel=1e-12)
    assert b["prop4"] == pytest.approx(8.544066440797e-06, rel=1e-10)


def test_table1_prop6_hand_computed() -> None:
    # m = 2, rho0 = 1, zeta = 0.5: (1 - sqrt(0.625)) / (2^1 * 1 * 1^-1)
    assert eps_upper_bounds(1.0, 2, 0.1, 0.1, 0.5)["prop6"] == pytest.approx(0.104715292478953, rel=1e-12)
    # m = 3, rho0 = 2, zeta = 0.3: (1 - sqrt(1.09 / 2)) / (2^3 * 2 * 2^0)
    assert eps_upper_bounds(2.0, 3, 0.25, 0.5, 0.3)["prop6"] == pytest.approx(0.016359927936771, rel=1e-12)
    # m = 4, rho0 = 0.5, zeta = 0.9: rho0^(m-3) = 0.5
    expect = (1 - math.sqrt((1 + 0.81) / 2)) / (2**5 * 3 * 0.5)
    assert eps_upper_bounds(0.5, 4, 0.05, 0.01, 0.9)["prop6"] == pytest.approx(expect, rel=1e-14)


def _b19_b21_bound(rho0: float, m: int, r_T: float, delta: float, closed_late: bool = True) -> float:
    """-(rho0-delta)^(m-1) A / B, with A from (B20) and B assembled from the component bounds of B21.

    The pieces: ||grad beta_bar_j|| <= 2m (rho0-delta)^(m-1) (A4 with m -> m-1), ||grad J|| <= 4 c^3 (A11),
    ||hess J|| <= 12 c^2 (A13), J <= c^4, ||hess beta_bar_j|| from (A5) with m -> m-1; the middle term
    32 m (rho0-delta)^5 / delta^2 as printed.  ``closed_late=False`` is the bracket as typeset in B21 (closed
    after its second term).
    """
    a = rho0 - delta
    c = 2 * rho0 - r_T - delta
    A = -2 * delta**4 * (((r_T + delta) / c) ** 2 + 1)  # (B20), last line
    grad_bbar = 2 * m * a ** (m - 1)
    grad_J, hess_J, J = 4 * c**3, 12 * c**2, c**4
    mm = m - 1  # beta_bar_j is a product like beta with m - 1 interior obstacles
    a5 = [a**mm, mm * a ** (mm - 1), (mm + 1) * (mm**2 + 1) * a ** (mm - 2), mm**2]
    if closed_late:
        hess_bbar_J = J * 2 * a**mm * sum(a5)
    else:
        hess_bbar_J = J * 2 * a**mm * (a5[0] + a5[1]) + a5[2] + a5[3]
    B = grad_bbar * grad_J * hess_J / (16 * (delta + r_T)) + 32 * m * a**5 / delta**2 + hess_bbar_J
    return -(a ** (m - 1)) * A / B


@pytest.mark.parametrize(
    ("rho0", "m", "r_T", "delta"),
    [(1.0, 1, 0.1, 0.05), (1.0, 2, 0.1, 0.3), (2.0, 3, 0.25, 0.5), (5.0, 5, 0.3, 0.2), (0.6, 4, 0.05, 0.01)],
)
def test_prop4_reading_matches_b19_b21(rho0: float, m: int, r_T: float, delta: float) -> None:
    got = eps_upper_bounds(rho0, m, r_T, delta, 0.5)["prop4"]
    assert got == pytest.approx(_b19_b21_bound(rho0, m, r_T, delta), rel=1e-12)
    # the reading matters: the bracket closed as typeset in B21 gives another number
    if m >= 2:
        other = _b19_b21_bound(rho0, m, r_T, delta, closed_late=False)
        assert abs(other - got) > 1e-6 * got


def test_eps_bounds_m0_m1() -> None:
    b0 = eps_upper_bounds(1.0, 0, 0.1, 0.1, 0.5)
    assert b0 == {"prop4": math.inf, "prop6": math.inf}
    b1 = eps_upper_bounds(1.0, 1, 0.1, 0.1, 0.5)
    assert b1["prop6"] == math.inf
    assert 0 < b1["prop4"] < math.inf
    # m = 1 by hand: a = 0.9, c = 1.8; bracket = a^0 + 0 + 1 * 1 * a^-2 + 0
    numer = 2 * 0.1**4 * ((0.2 / 1.8) ** 2 + 1)
    denom = 6 * 1.8**5 / 0.2 + 32 * 0.9**5 / 0.01 + 2 * 1.8**4 * (1 + 1 / 0.81)
    assert b1["prop4"] == pytest.approx(numer / denom, rel=1e-12)


# ----------------------------------------------------------------------------- Table 2 by hand


def test_table2_hand_computed() -> None:
    kb = k_lower_bounds(1.0, 2, 0.1, 0.1, 0.01)
    assert kb["prop3"] == pytest.approx(2 * 5 * 0.729 / (0.1 * 0.2**2), rel=1e-12)  # 1822.5
    assert kb["prop3"] == pytest.approx(1822.5, rel=1e-12)
    assert kb["prop5"] == pytest.approx(2 * 2 * 0.81 / 0.01, rel=1e-12)  # 324
    assert provable_k(kb) == 1823
    kb = k_lower_bounds(3.0, 4, 0.5, 0.25, 1e-4)
    assert kb["prop3"] == pytest.approx(2 * 9 * 2.75**3 / (0.5 * 0.26**2), rel=1e-12)
    assert kb["prop5"] == pytest.approx(8 * 2.75**2 / 0.0625, rel=1e-12)


def test_table2_m0() -> None:
    kb = k_lower_bounds(1.0, 0, 0.1, 0.2, 0.04)
    assert kb["prop5"] == 0.0
    assert kb["prop3"] == pytest.approx(2 * 0.8**3 / (0.1 * 0.4**2), rel=1e-12)  # 64


def test_provable_k_strictness() -> None:
    assert provable_k({"prop3": 10.0, "prop5": 3.0}) == 10  # k >= N(eps)
    assert provable_k({"prop3": 10.2, "prop5": 3.0}) == 11
    assert provable_k({"prop3": 3.0, "prop5": 10.0}) == 11  # k > k_1
    assert provable_k({"prop3": 3.0, "prop5": 10.5}) == 11
    assert provable_k({"prop3": 0.2, "prop5": 0.0}) == 1


# ----------------------------------------------------------------------------- input validation


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rho0": 0.0}, "rho0"),
        ({"rho0": -1.0}, "rho0"),
        ({"rho0": math.nan}, "rho0"),
        ({"rho0": math.inf}, "rho0"),
        ({"rho0": "big"}, "rho0"),
        ({"m": -1}, "m must"),
        ({"m": 1.5}, "m must"),
        ({"m": True}, "m must"),
        ({"r_T": 0.0}, "r_T"),
        ({"r_T": 2.0}, "r_T"),
        ({"delta": 0.0}, "delta"),
        ({"delta": -0.1}, "delta"),
        ({"delta": 1.0}, "delta"),
        ({"delta": math.nan}, "delta"),
        ({"zeta": 0.0}, "zeta"),
        ({"zeta": 1.0}, "zeta"),
        ({"zeta": 1.5}, "zeta"),
        ({"zeta": math.nan}, "zeta"),
        ({"zeta": None}, "zeta"),
    ],
)
def test_eps_bounds_bad_input(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"rho0": 1.0, "m": 2, "r_T": 0.1, "delta": 0.1, "zeta": 0.5}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        eps_upper_bounds(**args)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"eps": 0.0}, "eps"), ({"eps": -1.0}, "eps"), ({"eps": math.inf}, "eps"), ({"delta": 2.0}, "delta")],
)
def test_k_bounds_bad_input(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {"rho0": 1.0, "m": 2, "r_T": 0.1, "delta": 0.1, "eps": 1e-4}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        k_lower_bounds(**args)  # type: ignore[arg-type]


def test_error_message_says_what_to_do() -> None:
    with pytest.raises(ValueError, match=r"delta = 1.5 must be < rho0 = 1.0.*pick delta"):
        eps_upper_bounds(1.0, 2, 0.1, 1.5, 0.5)


# ----------------------------------------------------------------------------- certify


def _check_certificate(world: SphereWorld, cert: Certificate) -> None:
    g = float(world.min_gap())
    assert cert.min_gap == pytest.approx(g)
    assert 0 < cert.delta < g
    assert cert.eps > 0
    assert cert.delta + math.sqrt(cert.eps) <= g  # Assumption 2
    world.replace(separation=cert.separation)  # a world demanding that separation is still valid
    # k meets Table 2 at the certificate's delta and eps (recomputed through the public function)
    kb = k_lower_bounds(world.rho0, world.m, world.target_radius, cert.delta, cert.eps)
    assert cert.k_provable >= kb["prop3"]
    assert cert.k_provable > kb["prop5"]
    assert cert.k_provable == provable_k(kb)
    # eps is strictly below Table 1 at its delta and zeta
    if world.m >= 2:
        eb = eps_upper_bounds(world.rho0, world.m, world.target_radius, cert.delta, cert.zeta)
    else:
        eb = eps_upper_bounds(world.rho0, world.m, world.target_radius, cert.delta, 0.5)
    assert cert.eps < eb["prop4"]
    assert cert.eps < eb["prop6"]
    assert cert.eps_binding in ("prop4", "prop6", "assumption2")
    assert cert.k_binding in ("prop3", "prop5")
    json.dumps(cert.to_dict(), allow_nan=False)


def test_certify_two_obstacles() -> None:
    cert = certify(TWO, empirical=False)
    _check_certificate(TWO, cert)
    assert cert.min_gap_pair in ("target / boundary", "obstacle 0 / boundary", "obstacle 1 / boundary")
    # zeta -> r_T / (r_T + smallest obstacle-target gap) as eps -> 0; eps is tiny here
    gap_ot = math.hypot(0.5, 0.6) - 0.3
    assert cert.zeta == pytest.approx(0.1 / (0.1 + gap_ot), rel=1e-3)
    assert cert.zeta >= 0.1 / (0.1 + gap_ot)  # the shell B_j(eps) reaches towards the target
    # the provable k is in the hundreds (Table 2 is very conservative)
    assert 100 < cert.k_provable < 1000
    assert cert.k_binding == "prop3"
    # optimality over delta: no delta on an independent grid gives a smaller provable k
    g = cert.min_gap
    for d in np.linspace(0.01, 0.999, 60) * g:
        eb = eps_upper_bounds(1.0, 2, 0.1, d, cert.zeta)
        eps = 0.999 * min(eb["prop4"], eb["prop6"], (g - d) ** 2)
        assert provable_k(k_lower_bounds(1.0, 2, 0.1, d, eps)) >= cert.k_provable


def test_certify_given_zeta_and_errors() -> None:
    cert = certify(TWO, zeta=0.9, empirical=False)
    assert cert.zeta == 0.9 and cert.zeta_source == "given"
    _check_certificate(TWO, cert)
    with pytest.raises(ValueError, match="zeta"):
        certify(TWO, zeta=1.2, empirical=False)
    batch = SphereWorld(1.0, [[[0.5, 0.0]], [[-0.5, 0.0]]], [0.2], [[0.0, 0.6], [0.0, 0.6]], 0.1)
    with pytest.raises(ValueError, match="unbatched"):
        certify(batch)


def test_certify_m0_m1_and_3d() -> None:
    w0 = SphereWorld(1.0, np.zeros((0, 2)), np.zeros(0), [0.2, 0.1], 0.1)
    c0 = certify(w0, empirical=False)
    _check_certificate(w0, c0)
    assert c0.eps_bounds["prop4"] == math.inf and c0.eps_bounds["prop6"] == math.inf
    assert c0.eps_binding == "assumption2" and c0.k_bounds["prop5"] == 0.0
    assert c0.to_dict()["eps_bounds"] == {
        "prop4": None,
        "prop6": None,
        "assumption2": c0.eps_bounds["assumption2"],
    }
    w1 = SphereWorld(1.0, [[0.0, -0.3]], [0.2], [0.0, 0.5], 0.1)
    c1 = certify(w1, empirical=False)
    _check_certificate(w1, c1)
    assert c1.zeta is None and c1.eps_bounds["prop6"] == math.inf
    w3 = SphereWorld(1.0, [[0.5, 0.0, 0.0], [-0.5, 0.0, 0.1]], [0.2, 0.2], [0.0, 0.6, 0.0], 0.1)
    _check_certificate(w3, certify(w3, empirical=False))


def test_certify_with_empirical_two_obstacles() -> None:
    cert = certify(TWO, k_max_empirical=64)
    assert cert.k_empirical == 1.0
    assert cert.k_empirical < cert.k_provable
    d = cert.to_dict()
    assert d["k_empirical"] == 1.0 and d["empirical"]["k_stable"] == 1.0
    json.dumps(d, allow_nan=False)
    assert "provable k" in cert.summary()


# ----------------------------------------------------------------------------- empirical check


def test_kernel_matches_navfn() -> None:
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, size=(400, 2))
    x = x[TWO.contains(x)]
    for k in (1.0, 5.0, 300.0):
        g = grad_L(TWO, x, k)
        d = evaluate(TWO, x, k).direction
        np.testing.assert_allclose(g / np.linalg.norm(g, axis=-1, keepdims=True), d, atol=1e-12)
        h_ref = hess_log_phihat(TWO, x, k)
        np.testing.assert_allclose(hess_L(TWO, x, k), h_ref, rtol=1e-10, atol=1e-12 * np.abs(h_ref).max())
    assert np.isnan(grad_L(TWO, np.array([[0.5, 0.0]]), 1.0)).all()  # inside an obstacle


def _phi(world: SphereWorld, x: np.ndarray, k: float) -> np.ndarray:
    return evaluate(world, x, k).phi


def test_spurious_minimum_behind_wall() -> None:
    res = empirical_k(WALL, k_values=[1, 2, 3, 4, 8])
    assert res.k_empirical == 3.0 and res.k_stable == 3.0
    c1 = res.check(1.0)
    assert c1.complete and c1.index_sum == -1  # Poincare-Hopf: 1 - m
    (mn,) = c1.spurious_minima
    x_min = np.array(mn.x)
    assert abs(x_min[0]) < 1e-6 and -0.7 < x_min[1] < -0.6  # behind the wall, on the axis
    assert all(ev > 0 for ev in mn.eigenvalues)
    # independent check: phi at the point is below phi on a small circle around it
    th = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    for r in (1e-3, 1e-2):
        ring = x_min + r * np.stack([np.cos(th), np.sin(th)], axis=-1)
        assert np.all(_phi(WALL, ring, 1.0) > _phi(WALL, x_min, 1.0))
    # the gradient (not just its direction) vanishes there
    assert np.exp(evaluate(WALL, x_min, 1.0).log_grad_norm) < 1e-10
    # gradient descent started behind the wall stalls at that minimum at k = 1 ...
    x = np.array([0.05, -0.85])
    for _ in range(6000):
        x = x - 0.03 * evaluate(WALL, x, 1.0).grad
    assert np.linalg.norm(x - x_min) < 0.03 and _phi(WALL, x, 1.0) > 0.9
    # ... and reaches the target at k = 3
    x = np.array([0.05, -0.85])
    for _ in range(3000):
        x = x - 0.03 * evaluate(WALL, x, 3.0).grad
    assert _phi(WALL, x, 3.0) < 1e-6
    # the saddles found at k = 1 really are saddles: phi rises along one eigenvector and falls along the other
    for p in c1.points:
        if p.kind != "saddle":
            continue
        xs = np.array(p.x)
        lam, vec = np.linalg.eigh(hess_log_phihat(WALL, xs, 1.0))
        h = 1e-3
        up = _phi(WALL, np.stack([xs + h * vec[:, 1], xs - h * vec[:, 1]]), 1.0)
        down = _phi(WALL, np.stack([xs + h * vec[:, 0], xs - h * vec[:, 0]]), 1.0)
        assert lam[0] < 0 < lam[1]
        assert np.all(up > _phi(WALL, xs, 1.0)) and np.all(down < _phi(WALL, xs, 1.0))


def test_no_spurious_minimum_two_obstacles() -> None:
    res = empirical_k(TWO, k_values=[1, 16, 1024])
    assert res.k_empirical == 1.0 and res.k_stable == 1.0
    for c in res.checks:
        kinds = sorted(p.kind for p in c.points)
        assert kinds == ["maximum", "saddle", "saddle"], (c.k, kinds)  # m saddles + the target-ball maximum
        assert c.complete
        (mx,) = [p for p in c.points if p.kind == "maximum"]
        assert mx.in_target
        for p in c.points:  # every reported point is a zero of grad phi's direction field
            assert np.linalg.norm(grad_L(TWO, np.array([p.x]), c.k)) < 1e-8
    # at large k the saddles hug the obstacles (B.4: they lie in F_0(eps), beta_j = O(1/k))
    sad = [np.array(p.x) for p in res.check(1024.0).points if p.kind == "saddle"]
    for xs in sad:
        assert np.min(np.linalg.norm(TWO.obstacle_centers - xs, axis=-1)) - 0.2 < 5e-3


def test_non_monotone_in_k() -> None:
    res = empirical_k(ROW, k_values=[1, 2, 3, 4, 6, 8])
    bad = [c.k for c in res.checks if c.spurious_minima]
    assert bad == [1.0, 4.0]
    assert res.k_empirical == 2.0 and res.k_stable == 6.0
    assert all(c.complete for c in res.checks)


def test_empirical_3d() -> None:
    wall3 = SphereWorld(1.0, [[-0.25, 0.0, 0.0], [0.25, 0.0, 0.0]], [0.2, 0.2], [0.0, 0.5, 0.0], 0.1)
    res = empirical_k(wall3, k_values=[1, 64])
    assert res.k_empirical == 1.0  # in 3-D the robot can go around the wall: no minimum behind it
    c1 = res.check(1.0)
    assert c1.complete and c1.index_sum == 1  # Poincare-Hopf in 3-D: m - 1
    behind = [p for p in c1.points if p.x[1] < -0.5 and abs(p.x[0]) < 1e-6]
    assert len(behind) == 1 and behind[0].kind == "saddle" and behind[0].index == 1


def test_empirical_inputs() -> None:
    assert default_k_values(64) == [1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64]
    with pytest.raises(ValueError, match="k"):
        empirical_k(TWO, k_values=[])
    with pytest.raises(ValueError, match="k"):
        empirical_k(TWO, k_values=[0.5])
    with pytest.raises(KeyError):
        empirical_k(TWO, k_values=[1]).check(2.0)
    assert expected_index_sum(2, 3) == -2 and expected_index_sum(3, 3) == 2


def test_cli_run(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    p = argparse.ArgumentParser()
    add_arguments(p)
    out = tmp_path / "cert.json"
    world = json.dumps(SphereWorld(100.0, [[50.0, 0.0]], [20.0], [0.0, 60.0], 10.0).to_dict())
    assert run(p.parse_args(["--world", world, "--no-empirical", "--json", str(out)])) == 0
    text = capsys.readouterr().out
    assert "own units (rho0 = 100)" in text and "scaled to rho0 = 1" in text and "provable k" in text
    d = json.loads(out.read_text())
    assert len(d) == 2 and all(c["k_provable"] >= 1 for c in d.values())


def test_plot_certificate(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("matplotlib")
    cert = certify(TWO, empirical=False, n_delta=50)
    out = tmp_path / "phi.png"
    plot_certificate(cert, 10.0, out, title="two obstacles", grid=60)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    w3 = SphereWorld(1.0, [[0.4, 0.0, 0.0]], [0.2], [0.0, 0.0, 0.5], 0.1)
    with pytest.raises(ValueError, match="2-D worlds only"):
        plot_certificate(certify(w3, empirical=False, n_delta=50), 10.0, tmp_path / "x.png")
