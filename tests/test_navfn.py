"""navgame.core.navfn against independent computations.

* an mpmath evaluation of eq. (1) written directly from the paper (60 digits, plain ``J**k``), the gradient
  from the quotient rule ``grad phi = (J^k + beta)^(-1/k - 1) (beta grad J - J grad beta / k)`` with
  ``grad beta`` from (A3), itself checked against ``mpmath.diff``;
* central finite differences for the gradient and both Hessians;
* exact boundary values (Proposition 1, ``phi = 1`` and ``grad phi = -grad beta / (k J^k)`` on the boundary);
* batch == loop, broadcasting, serial == parallel, and the argument checks.

Tolerances: the stated ones (1e-10 on phi, 1e-8 on the gradient's log-magnitude and direction) plus the
error float64 cannot avoid at the given input, ``eps`` times the condition number of the quantities the
kernel rounds (``||x - x_T||^2 - r_T^2`` near the target sphere, ``beta_j`` near a boundary, ``g`` near a
critical point); the mpmath side computes that condition number too. Away from spheres and critical points
the extra term is far below the stated tolerance.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from navgame.core import fastmath, navfn_kernels
from navgame.core.navfn import (
    NavEval,
    evaluate,
    evaluate_batch,
    grad_phi,
    hess_log_phihat,
    hess_phi,
    log_phi,
    phi,
)
from navgame.core.world import InvalidWorldError, SphereWorld

EPS = np.finfo(float).eps
KS = (1.0, 2.0, 5.0, 50.0, 1e3, 1e4, 1e6)
SCALES = (1e-2, 1.0, 150.0, 1e3)
FIELDS = NavEval._fields


# ----------------------------------------------------------------------------- the mpmath reference


class Ref:
    """eq. (1) and its gradient at one point, 60 significant digits, plus float64 condition numbers."""

    def __init__(self, w: SphereWorld, x: np.ndarray, k: float, dps: int = 60) -> None:
        with mpmath.workdps(dps):
            mpf = mpmath.mpf
            X = [mpf(float(v)) for v in x]  # exact: every float64 is an mpf
            T = [mpf(float(v)) for v in w.target_center]
            Oc = [[mpf(float(v)) for v in row] for row in w.obstacle_centers]
            R = [mpf(float(v)) for v in w.obstacle_radii]
            n, m = len(X), len(R)
            K = mpf(k)
            dt2 = mpmath.fsum((X[i] - T[i]) ** 2 for i in range(n))
            s = dt2 - mpf(w.target_radius) ** 2
            J = s**2
            xx = mpmath.fsum(v**2 for v in X)
            b = [mpf(w.rho0) ** 2 - xx]  # beta_0 .. beta_m
            d2 = [mpmath.fsum((X[i] - Oc[j][i]) ** 2 for i in range(n)) for j in range(m)]
            b += [d2[j] - R[j] ** 2 for j in range(m)]
            self.inside = all(bi >= 0 for bi in b)
            if not self.inside:
                return
            beta = mpmath.fprod(b)
            D = J**K + beta
            self.phi = J / D ** (1 / K)
            gJ = [4 * s * (X[i] - T[i]) for i in range(n)]  # (A10) with the sign of s
            bbar = [mpmath.fprod(b[:i] + b[i + 1 :]) for i in range(m + 1)]
            gB = [
                -2 * X[i] * bbar[0] + mpmath.fsum(2 * (X[i] - Oc[j][i]) * bbar[j + 1] for j in range(m))
                for i in range(n)
            ]  # (A3)
            self.grad = [D ** (-1 / K - 1) * (beta * gJ[i] - J * gB[i] / K) for i in range(n)]
            gnorm = mpmath.sqrt(mpmath.fsum(v**2 for v in self.grad))
            self.log_phi = float(mpmath.log(self.phi)) if self.phi > 0 else -math.inf
            self.log_grad_norm = float(mpmath.log(gnorm)) if gnorm > 0 else -math.inf
            self.direction = np.array([float(v / gnorm) for v in self.grad]) if gnorm > 0 else np.zeros(n)
            self.phi_f = float(self.phi)
            self.grad_f = np.array([float(v) for v in self.grad])
            # --- float64 condition numbers of what the kernel rounds
            cond_s = float((dt2 + mpf(w.target_radius) ** 2) / abs(s)) if s != 0 else math.inf
            cond_b = [float((xx + mpf(w.rho0) ** 2) / b[0])] if b[0] > 0 else [math.inf]
            cond_b += [float((d2[j] + R[j] ** 2) / b[j + 1]) if b[j + 1] > 0 else math.inf for j in range(m)]
            if beta > 0 and J > 0:
                z = K * mpmath.log(J) - mpmath.log(beta)
                wgt = float(1 / (1 + mpmath.exp(z)))  # w = beta / (J^k + beta)
                lj, lb = float(mpmath.log(J)), float(mpmath.log(beta))
                # g = 4 (x - x_T) / s + (2/k) (x / b0 - sum (x - o_j) / b_j): sum of magnitudes / |g|
                terms = float(4 * mpmath.sqrt(dt2) / abs(s)) * (1 + cond_s)
                terms += float(2 * mpmath.sqrt(xx) / (K * b[0])) * (1 + cond_b[0])
                terms += sum(
                    float(2 * mpmath.sqrt(d2[j]) / (K * b[j + 1])) * (1 + cond_b[j + 1]) for j in range(m)
                )
                gvec = [4 * (X[i] - T[i]) / s + 2 / K * (X[i] / b[0] - mpmath.fsum(
                    (X[i] - Oc[j][i]) / b[j + 1] for j in range(m))) for i in range(n)]  # fmt: skip
                gn = float(mpmath.sqrt(mpmath.fsum(v**2 for v in gvec)))
                cond_g = terms / gn if gn > 0 else math.inf
                # error of log phi = w (d log J - d log beta / k) + rounding of z = k log J - log beta
                self.tol_log_phi = (
                    16 * EPS * (wgt * (2 * cond_s + sum(cond_b) / k + abs(lj) + abs(lb) / k) + 1)
                )
                # log |grad| = log phi + log w + log |g|; d log w = -(1 - w) dz
                err_z = 2 * cond_s * k + sum(cond_b) + k * abs(lj) + abs(lb)
                self.tol_log_grad = self.tol_log_phi + 16 * EPS * ((1 - wgt) * err_z + cond_g + 1)
                self.tol_dir = 16 * EPS * (cond_g + 1)
            else:
                self.tol_log_phi = self.tol_log_grad = self.tol_dir = 0.0


def check_against_ref(w: SphereWorld, x: np.ndarray, k: float, ev: NavEval | None = None) -> Ref:
    """Assert that navfn agrees with the mpmath reference at x (one world, one point)."""
    ref = Ref(w, x, k)
    if ev is None:
        ev = evaluate(w, x, k)
    ctx = f"x={x.tolist()} k={k:g} world={w.to_dict()}"
    if not ref.inside:
        for f in FIELDS:
            assert np.all(np.isnan(getattr(ev, f))), f"{f} must be NaN outside the free space: {ctx}"
        return ref
    assert 0.0 <= float(ev.phi) <= 1.0, ctx
    # phi: relative 1e-10 (plus float64's unavoidable error at this input)
    tol_lp = 1e-10 + ref.tol_log_phi
    assert float(ev.phi) == pytest.approx(ref.phi_f, rel=tol_lp, abs=1e-300), ctx
    assert float(ev.log_phi) == pytest.approx(ref.log_phi, rel=1e-10, abs=tol_lp), ctx
    # gradient: log-magnitude and direction to 1e-8, exact even where the gradient underflows
    tol_lg = 1e-8 + ref.tol_log_grad
    assert float(ev.log_grad_norm) == pytest.approx(ref.log_grad_norm, rel=1e-10, abs=tol_lg), ctx
    tol_d = 1e-8 + ref.tol_dir
    assert np.max(np.abs(ev.direction - ref.direction)) <= tol_d, (ev.direction, ref.direction, ctx)
    if ref.log_grad_norm > -math.inf:
        assert abs(float(np.linalg.norm(ev.direction)) - 1.0) <= 1e-14, ctx
    else:  # a critical point hit exactly (e.g. the target's center in a symmetric world): direction 0
        assert np.all(ev.direction == 0.0) and np.all(ev.grad == 0.0), ctx
    # grad itself wherever float64 holds it
    gref = math.exp(ref.log_grad_norm)  # (np.linalg.norm would underflow first)
    if gref > 1e-290:
        assert np.abs(ev.grad - ref.grad_f).max() <= 2 * (tol_lg + tol_d) * gref, (ev.grad, ref.grad_f, ctx)
    else:
        assert np.all(np.abs(ev.grad) <= 1e-289), ctx
    return ref


# ----------------------------------------------------------------------------- random worlds


@st.composite
def unit_worlds(draw: st.DrawFn) -> tuple[SphereWorld, np.ndarray]:
    """A random valid world in the unit workspace (n in {2, 3}, m in 0..4) and a few free-space points."""
    n = draw(st.sampled_from([2, 3]))
    m = draw(st.integers(0, 4))
    coord = st.floats(-0.9, 0.9, allow_nan=False, allow_subnormal=False)

    def center() -> np.ndarray:
        c = np.array([draw(coord) for _ in range(n)])
        norm = np.linalg.norm(c)
        return c if norm <= 0.9 else c * (0.9 / norm)

    spheres: list[tuple[np.ndarray, float]] = []
    for _ in range(m + 1):  # the target first, then the obstacles
        c = center()
        room = min([1.0 - np.linalg.norm(c)] + [np.linalg.norm(c - c2) - r2 for c2, r2 in spheres])
        assume(room > 0.03)
        spheres.append((c, draw(st.floats(0.2, 0.8)) * min(room, 0.4)))
    (tc, r_t), obstacles = spheres[0], spheres[1:]
    oc = np.array([c for c, _ in obstacles]).reshape(m, n)
    radii = np.array([r for _, r in obstacles])
    try:
        w = SphereWorld(1.0, oc, radii, tc, r_t)
    except InvalidWorldError:  # pragma: no cover - the construction above leaves a margin
        assume(False)
    pts = []
    for _ in range(draw(st.integers(1, 3))):
        p = np.array([draw(st.floats(-1.0, 1.0, allow_nan=False)) for _ in range(n)])
        if np.linalg.norm(p) >= 1.0:
            p *= 0.999 / np.linalg.norm(p)
        if bool(w.contains(p)):
            pts.append(p)
    assume(pts)
    return w, np.array(pts)


def scaled(w: SphereWorld, rho0: float) -> SphereWorld:
    return SphereWorld(
        rho0 * w.rho0, rho0 * w.obstacle_centers, rho0 * w.obstacle_radii, rho0 * w.target_center,
        rho0 * w.target_radius, validate=False,
    )  # fmt: skip


def random_world(rng: np.random.Generator, n: int, m: int, rho0: float = 1.0, batch: tuple[int, ...] = ()):
    """A (batch of) valid world(s) by rejection, with obstacle radii shared by the batch."""
    radii = rng.uniform(0.05, 0.15, m) * rho0
    r_t = 0.08 * rho0
    for _ in range(10_000):
        oc = rng.uniform(-0.75, 0.75, batch + (m, n)) * rho0
        tc = rng.uniform(-0.6, 0.6, batch + (n,)) * rho0
        w = SphereWorld(rho0, oc, radii, tc, r_t, validate=False)
        if np.all(w.min_gap() > 0.05 * rho0):
            w.check()
            return w
    raise RuntimeError("no valid world found")  # pragma: no cover


def free_points(rng: np.random.Generator, w: SphereWorld, count: int, clearance: float = 0.0) -> np.ndarray:
    """Uniform points of the free space (unbatched world) at least ``clearance`` from every boundary."""
    out = np.empty((0, w.n))
    while len(out) < count:
        p = rng.uniform(-w.rho0, w.rho0, (4 * count, w.n))
        ok = np.linalg.norm(p, axis=1) < w.rho0 - clearance
        if w.m:
            d = np.linalg.norm(p[:, None, :] - w.obstacle_centers, axis=-1)
            ok &= np.all(d > w.obstacle_radii + clearance, axis=1)
        dt = np.linalg.norm(p - w.target_center, axis=1)
        ok &= np.abs(dt - w.target_radius) > clearance
        out = np.concatenate([out, p[ok]])
    return out[:count]


# ----------------------------------------------------------------------------- (a) mpmath


def _mp_phi(w: SphereWorld, k: float, *X: mpmath.mpf) -> mpmath.mpf:
    """eq. (1) verbatim, for mpmath.diff."""
    mpf = mpmath.mpf
    n = len(X)
    s = (
        mpmath.fsum((X[i] - mpf(float(w.target_center[i]))) ** 2 for i in range(n))
        - mpf(w.target_radius) ** 2
    )
    beta = mpf(w.rho0) ** 2 - mpmath.fsum(v**2 for v in X)
    for j in range(w.m):
        dj = mpmath.fsum((X[i] - mpf(float(w.obstacle_centers[j, i]))) ** 2 for i in range(n))
        beta *= dj - mpf(float(w.obstacle_radii[j])) ** 2
    J = s**2
    return J / (J ** mpf(k) + beta) ** (1 / mpf(k))


def test_reference_gradient_matches_mpmath_diff() -> None:
    """The reference's quotient-rule gradient equals mpmath's numerical derivative of eq. (1)."""
    rng = np.random.default_rng(1)
    for n, m, k in ((2, 2, 1.0), (3, 3, 2.0), (2, 4, 5.0), (2, 0, 2.0)):
        w = random_world(rng, n, m)
        for x in free_points(rng, w, 2, clearance=0.05):
            ref = Ref(w, x, k, dps=40)
            with mpmath.workdps(40):
                assert abs(_mp_phi(w, k, *(mpmath.mpf(float(v)) for v in x)) - ref.phi) <= 1e-35 * ref.phi
                for i in range(n):
                    order = tuple(int(a == i) for a in range(n))
                    f = lambda *X: _mp_phi(w, k, *X)  # noqa: B023 - used right here
                    num = mpmath.diff(f, tuple(mpmath.mpf(float(v)) for v in x), order)
                    assert float(abs(num - ref.grad[i])) <= 1e-25 * float(abs(ref.grad[i]) + 1)


@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(unit_worlds())
def test_matches_mpmath_random_worlds(wx: tuple[SphereWorld, np.ndarray]) -> None:
    w1, pts1 = wx
    for rho0 in SCALES:
        w = scaled(w1, rho0)
        pts = pts1 * rho0
        for k in KS:
            batch = evaluate(w, pts, k)
            for i, x in enumerate(pts):
                single = evaluate(w, x, k)
                for f in FIELDS:  # the single-point fast path and the batch kernel agree bit for bit
                    np.testing.assert_array_equal(getattr(single, f), getattr(batch, f)[i])
                check_against_ref(w, x, k, single)


@pytest.mark.parametrize("rho0", SCALES)
@pytest.mark.parametrize("k", KS)
def test_matches_mpmath_near_boundaries(rho0: float, k: float) -> None:
    """Points 1e-12 (relative) outside every sphere, inside the target ball, and at its center."""
    w = SphereWorld(
        rho0, np.array([[0.5, 0.1], [-0.45, -0.2]]) * rho0, np.array([0.2, 0.15]) * rho0,
        np.array([0.05, 0.55]) * rho0, 0.1 * rho0,
    )  # fmt: skip
    rng = np.random.default_rng(7)
    pts = []
    for c, r, sign in [(np.zeros(2), rho0, -1.0), (w.target_center, w.target_radius, 1.0)] + [
        (w.obstacle_centers[j], w.obstacle_radii[j], 1.0) for j in range(w.m)
    ]:
        for _ in range(3):
            u = rng.normal(size=2)
            u /= np.linalg.norm(u)
            pts.append(c + u * (r + sign * 1e-12 * rho0))
    pts.append(w.target_center.copy())  # the target's center: a maximum of J inside the target ball
    pts.append(w.target_center + np.array([0.03, -0.05]) * rho0)
    for x in pts:
        check_against_ref(w, np.asarray(x), k)


# ----------------------------------------------------------------------------- (b), (c) finite differences


def _grad_log_phihat(w: SphereWorld, x: np.ndarray, k: float) -> np.ndarray:
    """g = grad (log J - log beta / k), written out in numpy for the test."""
    dT = x - w.target_center
    s = dT @ dT - w.target_radius**2
    g = 4.0 * dT / s + 2.0 * x / (w.rho0**2 - x @ x) / k
    for j in range(w.m):
        v = x - w.obstacle_centers[j]
        g -= 2.0 * v / (v @ v - w.obstacle_radii[j] ** 2) / k
    return g


def _log_phihat(w: SphereWorld, x: np.ndarray, k: float) -> float:
    dT = x - w.target_center
    lb = math.log(w.rho0**2 - x @ x)
    for j in range(w.m):
        v = x - w.obstacle_centers[j]
        lb += math.log(v @ v - w.obstacle_radii[j] ** 2)
    return 2.0 * math.log(abs(dT @ dT - w.target_radius**2)) - lb / k


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("k", [1.0, 2.0, 5.0, 10.0])
@pytest.mark.parametrize("rho0", [1.0, 150.0])
def test_grad_matches_finite_differences(n: int, k: float, rho0: float) -> None:
    rng = np.random.default_rng(int(k) + 10 * n)
    w = random_world(rng, n, 3, rho0)
    h = 1e-6 * rho0
    for x in free_points(rng, w, 20, clearance=0.03 * rho0):
        g = grad_phi(w, x, k)
        fd = np.array(
            [(float(phi(w, x + h * e, k)) - float(phi(w, x - h * e, k))) / (2 * h) for e in np.eye(n)]
        )
        # truncation O(h^2) relative, rounding of phi (<= 1) eps / h absolute
        assert np.linalg.norm(fd - g) <= 1e-5 * np.linalg.norm(g) + 20 * EPS / h, (x, g, fd)


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("k", [1.0, 3.0, 8.0])
def test_hess_phi_matches_finite_differences(n: int, k: float) -> None:
    rng = np.random.default_rng(100 + n + int(k))
    w = random_world(rng, n, 3)
    h = 1e-6
    pts = free_points(rng, w, 12, clearance=0.05)
    H = hess_phi(w, pts, k)
    assert H.shape == (len(pts), n, n)
    for x, Hx in zip(pts, H):
        fd = np.stack([(grad_phi(w, x + h * e, k) - grad_phi(w, x - h * e, k)) / (2 * h) for e in np.eye(n)])
        np.testing.assert_allclose(Hx, Hx.T, rtol=1e-12, atol=1e-14 * np.abs(Hx).max())
        assert np.abs(fd - Hx).max() <= 1e-5 * (np.abs(Hx).max() + 1e-8), (x, Hx, fd)
        np.testing.assert_array_equal(hess_phi(w, x, k), Hx)  # single point == batch


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("k", [1.0, 50.0, 1e4])
def test_hess_log_phihat_matches_finite_differences(n: int, k: float) -> None:
    rng = np.random.default_rng(200 + n + int(k))
    w = random_world(rng, n, 4)
    h = 1e-6
    pts = free_points(rng, w, 12, clearance=0.05)
    H = hess_log_phihat(w, pts, k)
    for x, Hx in zip(pts, H):
        g = _grad_log_phihat(w, x, k)
        fd1 = np.array(
            [(_log_phihat(w, x + h * e, k) - _log_phihat(w, x - h * e, k)) / (2 * h) for e in np.eye(n)]
        )
        assert np.abs(fd1 - g).max() <= 1e-6 * (np.abs(g).max() + 1)
        fd = np.stack(
            [
                (_grad_log_phihat(w, x + h * e, k) - _grad_log_phihat(w, x - h * e, k)) / (2 * h)
                for e in np.eye(n)
            ]
        )
        assert np.abs(fd - Hx).max() <= 1e-5 * (np.abs(Hx).max() + 1), (x, Hx, fd)
        # grad phi = phi w g with phi w > 0: the gradient's direction is g's (so their zeros coincide)
        d = evaluate(w, x, k).direction
        np.testing.assert_allclose(d, g / np.linalg.norm(g), atol=1e-9)


# ----------------------------------------------------------------------------- (d) boundary values


def _dyadic_world(n: int, rho0: float = 1.0) -> SphereWorld:
    """Spheres whose surfaces hold points where every distance is exact in float64."""
    oc = np.zeros((2, n))
    oc[0, 0], oc[1, 0] = 0.5, -0.5
    tc = np.zeros(n)
    tc[1] = 0.5
    return SphereWorld(rho0, oc * rho0, np.array([0.25, 0.125]) * rho0, tc * rho0, 0.125 * rho0)


def _surface_points(c: np.ndarray, r: float) -> list[np.ndarray]:
    pts = []
    for a in range(len(c)):
        for sgn in (1.0, -1.0):
            p = c.copy()
            p[a] += sgn * r
            pts.append(p)
    return pts


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("rho0", [1.0, 2.0**-7, 128.0])
def test_target_sphere_phi_zero_grad_zero(n: int, rho0: float) -> None:
    w = _dyadic_world(n, rho0)
    pts = np.array(_surface_points(w.target_center, w.target_radius))
    for k in KS:
        ev = evaluate(w, pts, k)
        np.testing.assert_array_equal(ev.phi, 0.0)
        np.testing.assert_array_equal(ev.log_phi, -np.inf)
        np.testing.assert_array_equal(ev.grad, 0.0)
        np.testing.assert_array_equal(ev.direction, 0.0)
        np.testing.assert_array_equal(ev.log_grad_norm, -np.inf)
        check_against_ref(w, pts[0], k)


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("rho0", [1.0, 2.0**-7, 128.0])
@pytest.mark.parametrize("k", KS)
def test_free_space_boundary_phi_one(n: int, rho0: float, k: float) -> None:
    w = _dyadic_world(n, rho0)
    cases = [(p, np.zeros(n), -1) for p in _surface_points(np.zeros(n), rho0)]  # workspace boundary
    for j in range(w.m):
        cases += [
            (p, w.obstacle_centers[j], j) for p in _surface_points(w.obstacle_centers[j], w.obstacle_radii[j])
        ]
    for x, c, j in cases:
        ev = evaluate(w, x, k)
        assert float(ev.phi) == 1.0 and float(ev.log_phi) == 0.0, x
        assert np.isfinite(float(ev.log_grad_norm)), x
        # the gradient points out of the free space: along x on the workspace boundary, into obstacle j
        outward = x / np.linalg.norm(x) if j < 0 else (c - x) / np.linalg.norm(c - x)
        np.testing.assert_allclose(ev.direction, outward, atol=1e-15)
        # and its magnitude is the limit ||grad beta|| / (k J^k), from mpmath
        ref = Ref(w, x, k)
        assert float(ref.phi) == 1.0
        assert float(ev.log_grad_norm) == pytest.approx(ref.log_grad_norm, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(ev.direction, ref.direction, atol=1e-15)
        assert not np.any(np.isnan(ev.grad))
        if 1e-280 < math.exp(min(ref.log_grad_norm, 700.0)) and ref.log_grad_norm < 700:
            assert np.all(np.isfinite(ev.grad)) and np.any(ev.grad != 0)
            np.testing.assert_allclose(ev.grad, ref.grad_f, rtol=1e-12, atol=0)
        elif ref.log_grad_norm > 710:  # beyond float64 (small worlds, large k): +-inf along the direction
            np.testing.assert_array_equal(ev.grad, np.where(outward == 0, 0.0, np.copysign(np.inf, outward)))
        # continuity: just inside the free space the gradient tends to the boundary value, with relative
        # error O(beta / J^k) + O(k delta |grad log J|) + O(delta / radius); beta ~ k J^k |grad phi| delta
        if k <= 5 and ref.log_grad_norm < 700:
            delta = 1e-8 * min(rho0, 1.0 / (k * math.exp(ref.log_grad_norm)))
            if delta > 1e-12 * rho0:
                ev2 = evaluate(w, x - delta * outward, k)
                assert float(ev2.log_grad_norm) == pytest.approx(float(ev.log_grad_norm), abs=1e-5)
                np.testing.assert_allclose(ev2.direction, ev.direction, atol=1e-5)
                assert 1.0 - float(ev2.phi) < 1e-6


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("rho0", SCALES)
def test_finite_in_closed_free_space_nan_outside(n: int, rho0: float) -> None:
    rng = np.random.default_rng(5 + n)
    w = random_world(rng, n, 4, rho0)
    pts = [free_points(rng, w, 2000)]
    # the target ball's interior (free space), its center included
    u = rng.normal(size=(200, n))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    pts.append(w.target_center + u * w.target_radius * rng.uniform(0, 0.999, (200, 1)))
    pts.append(w.target_center[None])
    # within 1e-12 (relative) of every boundary, on the free side (both sides of the target sphere)
    spheres = [(np.zeros(n), w.rho0, -1.0), (w.target_center, w.target_radius, 1.0)]
    spheres += [(w.target_center, w.target_radius, -1.0)]
    spheres += [(w.obstacle_centers[j], w.obstacle_radii[j], 1.0) for j in range(w.m)]
    for c, r, sgn in spheres:
        for off in (1e-12, 1e-9, 1e-6):
            u = rng.normal(size=(50, n))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            pts.append(c + u * (r + sgn * off * rho0))
    x = np.concatenate(pts)
    assert np.all(w.contains(x) | (np.linalg.norm(x - w.target_center, axis=1) < w.target_radius))
    for k in KS:
        ev = evaluate(w, x, k)
        for f in FIELDS:
            bad = ~np.isfinite(getattr(ev, f)).reshape(len(x), -1).all(axis=1)
            assert not bad.any(), (f, k, x[bad])
        assert np.all((ev.phi >= 0) & (ev.phi <= 1))
        assert np.all(ev.log_phi <= 0)
        np.testing.assert_allclose(np.linalg.norm(ev.direction, axis=1), 1.0, atol=1e-14)
    # strictly inside obstacles and outside the workspace: NaN everywhere
    bad = [
        w.obstacle_centers[j] + u[:20] * w.obstacle_radii[j] * rng.uniform(0, 0.999, (20, 1))
        for j in range(w.m)
    ]
    bad += [w.obstacle_centers[j][None] for j in range(w.m)]
    bad += [u[:20] * w.rho0 * rng.uniform(1.000001, 3.0, (20, 1))]
    bad += [np.full((1, n), np.nan), np.full((1, n), np.inf)]
    xb = np.concatenate(bad)
    for k in (1.0, 1e4):
        ev = evaluate(w, xb, k)
        for f in FIELDS:
            assert np.all(np.isnan(getattr(ev, f))), f


# ----------------------------------------------------------------------------- (e) batches and broadcasting


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("m", [0, 1, 4])
def test_batch_equals_loop(n: int, m: int) -> None:
    rng = np.random.default_rng(300 + 10 * n + m)
    B = 6
    w = random_world(rng, n, m, batch=(B,))
    x = np.stack([free_points(rng, w[b], 1)[0] for b in range(B)])
    for k in (1.0, 7.0, 1e4):
        ev = evaluate(w, x, k)
        assert ev.phi.shape == (B,) and ev.grad.shape == (B, n)
        for b in range(B):
            one = evaluate(w[b], x[b], k)
            assert one.phi.shape == () and one.grad.shape == (n,)
            for f in FIELDS:
                np.testing.assert_array_equal(getattr(ev, f)[b], getattr(one, f))
        # the low-level entry point, with and without preallocated outputs
        args = (w.rho0, w.obstacle_centers, w.obstacle_radii, w.target_center, w.target_radius, x, k)
        lo = evaluate_batch(*args)
        out = NavEval(np.empty(B), np.empty(B), np.empty((B, n)), np.empty((B, n)), np.empty(B))
        lo2 = evaluate_batch(*args, out=out)
        assert lo2 is out
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(lo, f), getattr(ev, f))
            np.testing.assert_array_equal(getattr(lo2, f), getattr(ev, f))
        # leading axes of length 1 are shared: one world for every point, one point for every world
        w0 = w[0]
        shared = evaluate_batch(
            w.rho0, w0.obstacle_centers[None].copy(), w.obstacle_radii, w0.target_center[None].copy(),
            w.target_radius, x, k,
        )  # fmt: skip
        np.testing.assert_array_equal(shared.log_phi, evaluate(w0, x, k).log_phi)
        one_x = evaluate_batch(
            w.rho0, w.obstacle_centers, w.obstacle_radii, w.target_center, w.target_radius, x[:1], k
        )
        np.testing.assert_array_equal(one_x.log_phi, evaluate(w, x[0], k).log_phi)


@pytest.mark.parametrize("n", [2, 3])
def test_points_broadcast_over_worlds(n: int) -> None:
    rng = np.random.default_rng(400 + n)
    B, P = 4, 5
    w = random_world(rng, n, 3, batch=(B,))
    x = rng.uniform(-1, 1, (P, 1, n))  # P points in each of the B worlds; some land in obstacles
    ev = evaluate(w, x, 5.0)
    assert ev.phi.shape == (P, B) and ev.grad.shape == (P, B, n)
    for p in range(P):
        for b in range(B):
            one = evaluate(w[b], x[p, 0], 5.0)
            for f in FIELDS:
                np.testing.assert_array_equal(getattr(ev, f)[p, b], getattr(one, f))
    # many points in one (unbatched) world, any leading shape
    w0 = w[0]
    xs = free_points(rng, w0, 12).reshape(3, 4, n)
    ev = evaluate(w0, xs, 5.0)
    assert ev.phi.shape == (3, 4) and ev.direction.shape == (3, 4, n)
    flat = evaluate(w0, xs.reshape(-1, n), 5.0)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(ev, f).reshape(getattr(flat, f).shape), getattr(flat, f))
    # one point shared by every world of a batch
    ev = evaluate(w, xs[0, 0], 5.0)
    assert ev.phi.shape == (B,)
    for b in range(B):
        np.testing.assert_array_equal(ev.phi[b], evaluate(w[b], xs[0, 0], 5.0).phi)
    # lists and integer arrays are accepted
    np.testing.assert_array_equal(evaluate(w0, xs[0, 0].tolist(), 5.0).phi, evaluate(w0, xs[0, 0], 5.0).phi)


def test_serial_and_parallel_identical() -> None:
    rng = np.random.default_rng(9)
    w = random_world(rng, 2, 4)
    x = free_points(rng, w, 2 * navfn_kernels.PARALLEL_MIN + 3)  # parallel kernel
    for k in (3.0, 1e4):
        big = evaluate(w, x, k)
        parts = [evaluate(w, x[i : i + 1000], k) for i in range(0, len(x), 1000)]  # serial kernel
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(big, f), np.concatenate([getattr(q, f) for q in parts]))


def test_numba_point_entry_matches_evaluate() -> None:
    """``eval_point`` (called from the simulator's kernels) gives the same numbers as evaluate."""
    rng = np.random.default_rng(11)
    for n in (2, 3):
        w = random_world(rng, n, 3)
        oc_strided = np.asfortranarray(w.obstacle_centers)  # any layout
        for x in free_points(rng, w, 5):
            ev = evaluate(w, x, 20.0)
            scratch = np.zeros((2, n))
            for oc in (w.obstacle_centers, oc_strided):
                lp, lg = navfn_kernels.eval_point(
                    x, oc, w.obstacle_radii, w.target_center, w.target_radius, w.rho0, 20.0, scratch, 0
                )
                assert lp == float(ev.log_phi) and lg == float(ev.log_grad_norm)
                np.testing.assert_array_equal(scratch[0], ev.direction)


def test_no_obstacles_world() -> None:
    for n in (2, 3):
        w = SphereWorld(1.0, np.zeros((0, n)), [], np.full(n, 0.25), 0.125)
        rng = np.random.default_rng(n)
        x = free_points(rng, w, 50)
        ev = evaluate(w, x, 4.0)
        assert np.all(np.isfinite(ev.phi))
        for xi in x[:5]:
            check_against_ref(w, xi, 4.0)


def _mixed_points(rng: np.random.Generator, w: SphereWorld, count: int) -> np.ndarray:
    """Free points mixed with every special case: on each sphere, inside obstacles, outside, NaN."""
    n = w.n
    pts = [free_points(rng, w, count)]
    u = rng.normal(size=(count // 4, n))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    pts.append(w.target_center + u * w.target_radius)  # (near) the target sphere
    pts.append(u * w.rho0 * 1.5)  # outside the workspace
    for j in range(w.m):
        pts.append(w.obstacle_centers[j] + u[:10] * w.obstacle_radii[j] * 0.5)  # inside obstacle j
    exact = _dyadic_world(n, w.rho0) if w.m == 2 else None
    if exact is not None:
        pts.append(np.array(_surface_points(exact.target_center, exact.target_radius)))
    pts.append(np.full((3, n), np.nan))
    x = np.concatenate(pts)
    return x[rng.permutation(len(x))]


@pytest.mark.parametrize("n", [2, 3])
def test_block_path_equals_point_path(n: int) -> None:
    """The vectorized block kernel and the one-point path give the same bits, special points included."""
    rng = np.random.default_rng(500 + n)
    worlds = [_dyadic_world(n), random_world(rng, n, 4), random_world(rng, n, 0, 150.0)]
    # beta's factors beyond (1e-150, 1e150): the block kernel hands these points to the scalar path
    worlds.append(scaled(_dyadic_world(n), 1e80))
    worlds.append(scaled(_dyadic_world(n), 1e-80))
    for w in worlds:
        x = _mixed_points(rng, w, 700)  # several blocks of 256, the last one partial
        for k in (2.0, 1e4):
            batch = evaluate(w, x, k)
            for i in range(len(x)):
                one = evaluate(w, x[i], k)
                for f in FIELDS:
                    np.testing.assert_array_equal(
                        getattr(batch, f)[i], getattr(one, f), err_msg=f"{f} {x[i]}"
                    )
    for w in worlds[-2:]:
        for x in free_points(rng, w, 3, clearance=0.01 * w.rho0):
            check_against_ref(w, x, 3.0)


def test_exp_log_accuracy() -> None:
    """The kernel's own exp and log (fdlibm's algorithms, vectorizable) are within 1 ulp of the truth."""
    rng = np.random.default_rng(12)
    xs = np.concatenate(
        [np.exp(rng.uniform(-744, 709, 1500)), rng.uniform(0.5, 2.0, 300), 1 + rng.uniform(-1e-9, 1e-9, 100)]
    )
    xs = np.concatenate([xs, [5e-324, 1e-310, 2.2250738585072014e-308, 1.0, 2.0, np.finfo(float).max]])
    for v in xs:
        got = fastmath.log_scalar(float(v))
        true = mpmath.log(mpmath.mpf(float(v)))
        assert abs(got - float(true)) <= np.spacing(abs(float(true))), v
    ys = np.concatenate(
        [rng.uniform(-745, 709.7, 1500), rng.uniform(-1, 1, 300), rng.uniform(-1e-9, 1e-9, 100)]
    )
    for v in ys:
        got = fastmath.exp_scalar(float(v))
        true = float(mpmath.exp(mpmath.mpf(float(v))))
        tol = np.spacing(true) if true >= 2.2250738585072014e-308 else 5e-324  # subnormal: absolute
        assert abs(got - true) <= tol, v
    assert fastmath.log_scalar(0.0) == -np.inf and fastmath.log_scalar(np.inf) == np.inf
    assert np.isnan(fastmath.log_scalar(-1.0)) and np.isnan(fastmath.log_scalar(np.nan))
    assert (
        fastmath.exp_scalar(-np.inf) == 0.0
        and fastmath.exp_scalar(np.inf) == np.inf
        and fastmath.exp_scalar(710.0) == np.inf
    )
    assert (
        fastmath.exp_scalar(-746.0) == 0.0
        and np.isnan(fastmath.exp_scalar(np.nan))
        and fastmath.exp_scalar(0.0) == 1.0
    )


# ----------------------------------------------------------------------------- (f) argument checks


@pytest.mark.parametrize("k", [0.0, 0.5, -1.0, math.nan, math.inf, -math.inf, "abc", None])
def test_bad_k_rejected(k: object) -> None:
    w = _dyadic_world(2)
    x = np.array([0.0, 0.0])
    for fn in (evaluate, phi, log_phi, grad_phi, hess_phi, hess_log_phihat):
        with pytest.raises(ValueError, match="k must be a finite number >= 1"):
            fn(w, x, k)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="k must be"):
        evaluate_batch(1.0, np.zeros((1, 0, 2)), np.zeros(0), np.zeros((1, 2)), 0.1, np.zeros((1, 2)), k)  # type: ignore[arg-type]


def test_integer_and_numpy_k_accepted() -> None:
    w = _dyadic_world(2)
    x = np.array([0.1, 0.0])
    ref = evaluate(w, x, 3.0)
    for k in (3, np.float64(3.0), np.int64(3), np.float32(3.0)):
        np.testing.assert_array_equal(evaluate(w, x, k).phi, ref.phi)  # type: ignore[arg-type]


@pytest.mark.parametrize("shape", [(), (3,), (1,), (5, 3), (2, 4, 1)])
def test_bad_x_shape_rejected(shape: tuple[int, ...]) -> None:
    w = _dyadic_world(2)
    with pytest.raises(ValueError, match=r"x must have shape \(\.\.\., 2\)"):
        evaluate(w, np.zeros(shape), 2.0)


def test_x_not_broadcasting_against_batch_rejected() -> None:
    rng = np.random.default_rng(3)
    w = random_world(rng, 2, 2, batch=(3,))
    with pytest.raises(ValueError, match="does not broadcast"):
        evaluate(w, np.zeros((4, 2)), 2.0)


def test_evaluate_batch_shape_checks() -> None:
    oc, orad, tc, x = np.zeros((3, 1, 2)), np.array([0.1]), np.zeros((3, 2)), np.zeros((3, 2))
    with pytest.raises(ValueError, match="evaluate_batch"):
        evaluate_batch(1.0, oc, orad, tc, 0.1, np.zeros((2, 2)), 2.0)  # B disagrees
    with pytest.raises(ValueError, match="evaluate_batch"):
        evaluate_batch(1.0, oc, np.zeros(2), tc, 0.1, x, 2.0)  # m disagrees
    with pytest.raises(ValueError, match="evaluate_batch"):
        evaluate_batch(1.0, oc[0], orad, tc, 0.1, x, 2.0)  # not (B, m, n)
    with pytest.raises(ValueError, match="evaluate_batch"):
        evaluate_batch(1.0, np.zeros((3, 1, 4)), orad, np.zeros((3, 4)), 0.1, np.zeros((3, 4)), 2.0)  # n = 4
    bad_out = NavEval(np.empty(2), np.empty(3), np.empty((3, 2)), np.empty((3, 2)), np.empty(3))
    with pytest.raises(ValueError, match="out arrays"):
        evaluate_batch(1.0, oc, orad, tc, 0.1, x, 2.0, out=bad_out)
