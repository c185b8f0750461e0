"""One benchmark cell measured both ways: per-start bisection against a fine-grid logistic fit, on the same starts.

    python studies/critical_vs_grid.py [--starts 200] [--fine 49] [--scenario swarm4]
        [--controller navfn:k=2] [--adversary swarm:nu1=3,nu2=5]

* **Bisection** (critical mode of ``navgame bench``, :func:`navgame.bench.chunks.critical_ratios`): every start
  on a probe grid of 8 ratios in [0.25, 8], then bisected in log ratio to 1 %; the threshold is the median
  critical ratio with its distribution-free order-statistic 95 % interval
  (:func:`navgame.bench.critical_stats.median_threshold`).
* **Fine grid**: the same starts at every one of ``--fine`` log-spaced ratios in [0.25, 8] (one batch), the
  maximum-likelihood logistic threshold with its start-resampling bootstrap 95 % interval
  (:func:`navgame.bench.stats.fit_threshold`).

Prints both thresholds with their intervals, where the fine grid's empirical capture rate crosses 50 % upward
(no model: for monotone starts it brackets the median critical ratio), whether the intervals overlap
(:func:`navgame.bench.critical_stats.intervals_agree`), the non-monotone starts, and the episodes each used.
Rule as in the benchmark: robot speed fixed (0.3 rho0/s), obstacles at v_robot / ratio, 60 s horizon.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from navgame.bench.chunks import critical_ratios
from navgame.bench.config import SEED_STRIDE
from navgame.bench.critical import Status, log_grid
from navgame.bench.critical_stats import intervals_agree, median_threshold
from navgame.bench.ratios import CriticalSettings
from navgame.bench.stats import fit_threshold
from navgame.game import scenarios
from navgame.game.rollout import rollout
from navgame.policies import make_adversary, make_controller
from navgame.sim import CAPTURE


def main() -> None:
    """Run the cell both ways and print the comparison."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="swarm4")
    p.add_argument("--controller", default="navfn:k=2")
    p.add_argument("--adversary", default="swarm:nu1=3,nu2=5")
    p.add_argument("--starts", type=int, default=200)
    p.add_argument("--fine", type=int, default=49, help="ratios of the fine grid (log-spaced, 0.25-8)")
    p.add_argument("--probes", type=int, default=8)
    p.add_argument("--rtol", type=float, default=0.01)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sc = scenarios.make(a.scenario)
    ctrl, adv = make_controller(a.controller), make_adversary(a.adversary)
    seeds = a.seed * SEED_STRIDE + np.arange(a.starts, dtype=np.int64)
    settings = CriticalSettings(0.25, 8.0, a.rtol, a.probes)
    rollout(sc, ctrl, adv, seeds[:2])  # compile outside the timings

    t0 = time.time()
    cr, _ratios, _ep, _evals = critical_ratios(sc, ctrl, adv, seeds, settings)
    est = median_threshold(cr)
    t_bis = time.time() - t0

    t0 = time.time()
    fine = log_grid(0.25, 8.0, a.fine)
    ratios = np.tile(fine, a.starts)
    ep = rollout(sc, ctrl, adv, np.repeat(seeds, a.fine), v_obstacle_max=sc.params.v_robot_max / ratios)
    captured = (ep.outcome == CAPTURE).reshape(a.starts, a.fine).T.astype(np.float64)
    fit = fit_threshold(fine, captured, n_boot=1000, seed=a.seed)
    t_grid = time.time() - t0

    n_fine = a.starts * a.fine
    print(
        f"cell: {a.scenario} / {a.controller} / {a.adversary}; {a.starts} starts (seeds {seeds[0]}..{seeds[-1]})"
    )
    print(f"rule: v_robot = {sc.params.v_robot_max:g} rho0/s, v_obstacle = v_robot / r, horizon "
          f"{sc.params.horizon} x {sc.params.dt:g} s = {sc.params.horizon * sc.params.dt:g} s")  # fmt: skip
    print(f"bisection  : median critical ratio {est.threshold:.3f}  95% CI [{est.ci_low:.3f}, {est.ci_high:.3f}]"
          f"  ({est.status}; order-statistic coverage {est.coverage:.3f})")  # fmt: skip
    counts = ", ".join(f"{s.name} {cr.count(s)}" for s in Status)
    print(f"             starts: {counts}; probes {a.probes}, rtol {a.rtol:g}, {cr.calls} batches")
    print(f"             episodes: {cr.episodes} ({cr.episodes / a.starts:.1f} per start), {t_bis:.1f} s")
    print(f"fine grid  : logistic threshold     {fit.threshold:.3f}  95% CI [{fit.ci_low:.3f}, {fit.ci_high:.3f}]"
          f"  ({fit.status}; {a.fine} ratios, bootstrap over starts)")  # fmt: skip
    rate = captured.mean(axis=1)
    up = [i for i in range(a.fine - 1) if rate[i] < 0.5 <= rate[i + 1]]
    cross = ", ".join(f"{fine[i]:.3f}-{fine[i + 1]:.3f} ({rate[i]:.0%} -> {rate[i + 1]:.0%})" for i in up)
    print(f"             empirical capture rate reaches 50 % (upward) between: {cross or 'nowhere'}")
    print(f"             episodes: {n_fine} ({a.fine} per start), {t_grid:.1f} s")
    print(f"agree (intervals overlap): {intervals_agree(est, fit)}")
    print(f"bisection used {cr.episodes / n_fine:.0%} of the fine grid's episodes")
    if fit.note:
        print(f"fine-grid note: {fit.note}")
    if est.note:
        print(f"bisection note: {est.note}")


if __name__ == "__main__":
    main()
