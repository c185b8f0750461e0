"""Speed and accuracy of navgame.core.navfn against two numpy implementations of eq. (1), measured in one run.

(a) straightforward numpy: ``phi = J / (J**k + beta)**(1/k)``, gradient by the chain rule;
(b) careful numpy in log space (``logaddexp``, exact at any k), the same maths as the kernel;
(c) ``navgame.core.navfn.evaluate`` (numba, one fused pass per point; ``prange`` for batches >= 4096 points),
    also timed on one thread for a like-for-like comparison with single-threaded numpy.

For m = 2, 4, 8 obstacles in a random valid 2-D world it times a batch of ``--points`` free-space points
(best of ``--repeats``), prints microseconds per point and the ratios, the cost of a single point, and
checks (c) against (b) at k = 10 and k = 1e4 (where (a) overflows: it reports how often (a) is wrong).

    python benchmarks/navfn.py [--points 100000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import timeit
from collections.abc import Callable

import numba
import numpy as np

from navgame.core.navfn import NavEval, evaluate, evaluate_batch
from navgame.core.world import SphereWorld

Impl = Callable[[SphereWorld, np.ndarray, float], tuple[np.ndarray, ...]]


# ----------------------------------------------------------------------------- (a) straightforward


def numpy_direct(w: SphereWorld, x: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray]:
    """eq. (1) as written: phi = J / (J^k + beta)^(1/k); grad by the chain rule. Returns (phi, grad)."""
    dT = x - w.target_center
    s = np.sum(dT * dT, axis=-1) - w.target_radius**2
    J = s**2
    gJ = 4.0 * s[:, None] * dT
    b0 = w.rho0**2 - np.sum(x * x, axis=-1)
    dO = x[:, None, :] - w.obstacle_centers  # (P, m, n)
    bj = np.sum(dO * dO, axis=-1) - w.obstacle_radii**2  # (P, m)
    beta = b0 * np.prod(bj, axis=-1)
    # grad beta = -2 x beta_bar_0 + sum_j 2 (x - o_j) beta_bar_j   (A3)
    gB = -2.0 * x * (beta / b0)[:, None] + np.sum(2.0 * dO * (beta[:, None] / bj)[:, :, None], axis=1)
    D = J**k + beta
    Dk = D ** (1.0 / k)
    ph = J / Dk
    grad = gJ / Dk[:, None] - (J / k * D ** (-1.0 / k - 1.0))[:, None] * (k * J ** (k - 1.0))[:, None] * gJ
    grad -= (J / k * D ** (-1.0 / k - 1.0))[:, None] * gB
    return ph, grad


# ----------------------------------------------------------------------------- (b) careful log space


def numpy_logspace(w: SphereWorld, x: np.ndarray, k: float) -> NavEval:
    """The kernel's maths in numpy: log phi = -softplus(-z)/k, grad = phi w g, z = k log J - log beta."""
    dT = x - w.target_center
    dt = np.sqrt(np.einsum("pi,pi->p", dT, dT))
    s = (dt - w.target_radius) * (dt + w.target_radius)
    xn = np.sqrt(np.einsum("pi,pi->p", x, x))
    b0 = (w.rho0 - xn) * (w.rho0 + xn)
    dO = x[:, None, :] - w.obstacle_centers
    do = np.sqrt(np.einsum("pji,pji->pj", dO, dO))
    bj = (do - w.obstacle_radii) * (do + w.obstacle_radii)
    log_beta = np.log(b0) + np.log(bj).sum(axis=1)
    lj = 2.0 * np.log(np.abs(s))
    z = k * lj - log_beta
    lphi = -np.logaddexp(0.0, -z) / k
    lw = -np.logaddexp(0.0, z)
    g = 4.0 * dT / s[:, None] + (2.0 / k) * (x / b0[:, None] - (dO / bj[:, :, None]).sum(axis=1))
    gn = np.sqrt(np.einsum("pi,pi->p", g, g))
    lg = lphi + lw + np.log(gn)
    d = g / gn[:, None]
    return NavEval(np.exp(lphi), lphi, np.exp(lg)[:, None] * d, d, lg)


# ----------------------------------------------------------------------------- helpers


def random_world(rng: np.random.Generator, m: int) -> SphereWorld:
    radii = rng.uniform(0.08, 0.15, m)
    for _ in range(100_000):
        oc = rng.uniform(-0.75, 0.75, (m, 2))
        tc = rng.uniform(-0.6, 0.6, 2)
        w = SphereWorld(1.0, oc, radii, tc, 0.08, validate=False)
        if float(w.min_gap()) > 0.04:
            w.check()
            return w
    raise RuntimeError(f"no valid world with {m} obstacles found")


def free_points(rng: np.random.Generator, w: SphereWorld, count: int) -> np.ndarray:
    out = np.empty((0, 2))
    while len(out) < count:
        p = rng.uniform(-1.0, 1.0, (2 * count, 2))
        out = np.concatenate([out, p[w.contains(p)]])
    return np.ascontiguousarray(out[:count])


CLOCK: Callable[[], float] = time.perf_counter


def best_time(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm up (and compile)
    best = np.inf
    for _ in range(repeats):
        t0 = CLOCK()
        fn()
        best = min(best, CLOCK() - t0)
    return best


def per_call_us(fn: Callable[[], object], budget_s: float = 0.2) -> float:
    fn()
    number = max(10, int(budget_s / max(timeit.timeit(fn, number=10) / 10, 1e-9)))
    return min(timeit.repeat(fn, number=number, repeat=5, timer=CLOCK)) / number * 1e6


def time_batch(w: SphereWorld, x: np.ndarray, k: float, repeats: int, multithread: bool) -> tuple[float, ...]:
    """Microseconds per point of (a), (b), (c) on all threads (NaN if skipped), (c) on one thread."""
    P = len(x)
    with np.errstate(all="ignore"):
        ta = best_time(lambda: numpy_direct(w, x, k), repeats)
        tb = best_time(lambda: numpy_logspace(w, x, k), repeats)
    tc = best_time(lambda: evaluate(w, x, k), repeats) if multithread else np.nan
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        tc1 = best_time(lambda: evaluate(w, x, k), repeats)
    finally:
        numba.set_num_threads(threads)
    return ta / P * 1e6, tb / P * 1e6, tc / P * 1e6, tc1 / P * 1e6


def compare(w: SphereWorld, x: np.ndarray, k: float) -> tuple[float, ...]:
    """(c) against (b): max errors; (a) against (c): fractions wrong, NaN/inf, exactly 1."""
    with np.errstate(all="ignore"):
        a_phi, a_grad = numpy_direct(w, x, k)
        b = numpy_logspace(w, x, k)
    c = evaluate(w, x, k)
    fin = np.isfinite(b.log_grad_norm)
    rel_phi = np.max(np.abs(c.phi - b.phi) / b.phi)
    d_lphi = np.max(np.abs(c.log_phi - b.log_phi) / np.maximum(1.0, np.abs(b.log_phi)))
    d_lg = np.max(np.abs(c.log_grad_norm[fin] - b.log_grad_norm[fin]))
    d_dir = np.max(np.abs(c.direction - b.direction))
    with np.errstate(all="ignore"):
        a_phi_bad = ~np.isfinite(a_phi) | (np.abs(a_phi - c.phi) > 1e-6 * c.phi)
        gnorm = np.exp(c.log_grad_norm)
        a_grad_bad = ~np.all(np.isfinite(a_grad), axis=1) | (
            np.linalg.norm(a_grad - c.grad, axis=1) > 1e-6 * np.maximum(gnorm, 1e-300)
        )
    a_nan = np.mean(~np.isfinite(a_phi))
    a_one = np.mean(a_phi == 1.0)
    return rel_phi, d_lphi, d_lg, d_dir, a_phi_bad.mean(), a_grad_bad.mean(), a_nan, a_one


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=100_000, help="points per batch (default 100000)")
    ap.add_argument(
        "--repeats", type=int, default=5, help="timed repeats per measurement, best taken (default 5)"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--clock",
        choices=("wall", "cpu"),
        default="wall",
        help="wall: elapsed time (default); cpu: this thread's CPU time, robust on a loaded machine "
        "(single-threaded numbers only: the multi-threaded column is then skipped)",
    )
    args = ap.parse_args(argv)
    global CLOCK
    CLOCK = time.perf_counter if args.clock == "wall" else time.thread_time
    rng = np.random.default_rng(args.seed)
    threads = numba.get_num_threads()
    print(
        f"navfn benchmark: {args.points} points, best of {args.repeats}, {args.clock} clock; numpy {np.__version__}, "
        f"numba {numba.__version__} ({threads} threads, {os.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.1f}), {platform.processor() or platform.machine()}"
    )
    if os.getloadavg()[0] > (os.cpu_count() or 1) and args.clock == "wall":
        print("warning: the machine is busy; wall-clock numbers are inflated (try --clock cpu)")
    k_time = 10.0
    rows = []
    checks = []
    for m in (2, 4, 8):
        w = random_world(rng, m)
        x = free_points(rng, w, args.points)
        rows.append(time_batch(w, x, k_time, args.repeats, multithread=args.clock == "wall"))
        for k in (10.0, 1e4):
            checks.append((m, k) + compare(w, x, k))

    print(f"\nbatch of {args.points} points, k = {k_time:g}: microseconds per point (lower is better)")
    head = (
        f"{'m':>3} | {'(a) numpy direct':>16} | {'(b) numpy log':>13} | {'(c) navgame':>11} | "
        f"{'(c) 1 thread':>12} | {'(c) vs (a)':>10} | {'(c) vs (b)':>10} | {'(c,1t) vs (b)':>13}"
    )
    print(head)
    print("-" * len(head))
    for m, (ua, ub, uc, uc1) in zip((2, 4, 8), rows):
        c_col = f"{uc:>11.4f}" if uc == uc else f"{'-':>11}"
        r_a = (
            f"{ua / uc:>9.1f}x" if uc == uc else f"{ua / uc1:>9.1f}x"
        )  # vs the 1-thread run under --clock cpu
        r_b = f"{ub / uc:>9.1f}x" if uc == uc else f"{'-':>10}"
        print(
            f"{m:>3} | {ua:>16.4f} | {ub:>13.4f} | {c_col} | {uc1:>12.4f} | {r_a} | {r_b} | {ub / uc1:>12.1f}x"
        )

    # one point on a batch of one
    w = random_world(rng, 4)
    x1 = free_points(rng, w, 1)
    x0 = x1[0]
    out = NavEval(np.empty(1), np.empty(1), np.empty((1, 2)), np.empty((1, 2)), np.empty(1))
    oc, tc_ = w.obstacle_centers[None], w.target_center[None]
    with np.errstate(all="ignore"):
        s_a = per_call_us(lambda: numpy_direct(w, x1, k_time))
        s_b = per_call_us(lambda: numpy_logspace(w, x1, k_time))
    s_c = per_call_us(lambda: evaluate(w, x0, k_time))
    s_cb = per_call_us(lambda: evaluate(w, x1, k_time))
    s_lo = per_call_us(
        lambda: evaluate_batch(w.rho0, oc, w.obstacle_radii, tc_, w.target_radius, x1, k_time, out=out)
    )
    print(f"\none point (m = 4, k = {k_time:g}): microseconds per call")
    print(f"  (a) numpy direct, batch of 1               {s_a:8.2f}")
    print(f"  (b) numpy log space, batch of 1            {s_b:8.2f}")
    print(f"  (c) navgame evaluate(world, x (n,))        {s_c:8.2f}   {s_b / s_c:5.1f}x faster than (b)")
    print(f"  (c) navgame evaluate(world, x (1, n))      {s_cb:8.2f}")
    print(f"  (c) navgame evaluate_batch(..., out=...)   {s_lo:8.2f}")

    print("\nagreement of (c) with (b), and how often (a) is wrong (|error| > 1e-6 relative, NaN or inf)")
    head = (
        f"{'m':>3} {'k':>6} | {'max rel phi':>11} | {'max log phi':>11} | {'max d log|grad|':>15} | "
        f"{'max d dir':>9} | {'(a) phi wrong':>13} | {'(a) grad wrong':>14} | {'(a) NaN/inf':>11} | {'(a) phi==1':>10}"
    )
    print(head)
    print("-" * len(head))
    for m, k, rp, lp, lg, dd, apw, agw, an, a1 in checks:
        print(
            f"{m:>3} {k:>6g} | {rp:>11.1e} | {lp:>11.1e} | {lg:>15.1e} | {dd:>9.1e} | {apw:>12.1%} | "
            f"{agw:>13.1%} | {an:>10.1%} | {a1:>9.1%}"
        )
    worst = max(max(c[2], c[3], c[4], c[5]) for c in checks)
    print(f"\n(c) matches (b) to {worst:.1e} at k = 10 and 1e4 ({'OK' if worst < 1e-9 else 'MISMATCH'})")


if __name__ == "__main__":
    main()
