"""Calibrate the swarming scenarios (Figs. 4-5): which parameters block the robot at speed ratio 2 and let
it through at ratio 3 within the same horizon?

The paper gives no swarm parameters, speeds or start positions for Figs. 4-5. This script searches a grid
over the swarm law ``V(d) = 1/(nu1 d)^2 + log^2(nu2 d)`` (``nu1`` and the location ``d*`` of V's minimum,
from which ``nu2 = exp(1 / (nu1 d*)^2) / d*``), the swarm's ``gain``, ``w_robot``, ``w_target``, the obstacle
radius, the obstacles' start configuration and the navigation function's ``k``, for the two-obstacle
geometry of ``fig4``/``fig5`` (family ``pair``) and the four-obstacle ``swarm4`` (family ``four``).

For each setting it runs ``--episodes`` jittered episodes (``Scenario.sample_start`` with seeds) at ratio 3
with the scenario's horizon ``H`` and at ratio 2 with ``2H`` (outcomes at ``H`` are read off the same run:
a capture at step ``<= H``). The robot uses the scenario's navfn controller with the setting's ``k``. The
score is::

    score = capture3(H) - capture2(2H) - collision2(2H)

i.e. the fraction that gets through at ratio 3 minus the fraction of ratio-2 episodes that are *not*
genuinely blocked (a block must still hold at twice the horizon, and a collision is not a block).

All settings of one (family, radius, k) group and ratio run in one :class:`navgame.sim.batch.BatchSim` batch,
with a per-world copy of the swarm law (:class:`PerWorldSwarm`, checked against
:class:`navgame.policies.adversaries.SwarmAdversary` at start-up).

Examples::

    # stage 1: a seeded random sample of each family's grid, 16 episodes per setting
    python studies/calibrate_swarm.py search --family pair --n-settings 240 --out runs/cal/pair.csv
    # stage 2: re-run the best settings on fresh seeds with more episodes
    python studies/calibrate_swarm.py verify runs/cal/pair.csv --top 8 --episodes 64 --out runs/cal/v.csv
    # the shipped defaults: ratios 2 and 3 at H, 2H (and 4H for ratio 2), and jitter robustness
    python studies/calibrate_swarm.py defaults --episodes 128
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import math
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.core.world import SphereWorld
from navgame.game.rollout import rollout
from navgame.game.scenarios import Scenario, make
from navgame.policies import Adversary, make_adversary
from navgame.policies.adversaries import SwarmAdversary
from navgame.sim import CAPTURE, COLLISION, BatchSim

FloatArray = NDArray[np.float64]

FAMILY_SCENARIO = {"pair": "fig4", "four": "swarm4"}

# ------------------------------------------------------------------------------------------ the grid

GRID: dict[str, dict[str, Sequence[Any]]] = {
    "pair": {
        "nu1": (2.0, 3.0, 5.0),
        "dstar": (0.25, 0.4, 0.6),
        "gain": (1.0, 5.0),
        "w_robot": (1.0, 3.0),
        "w_target": (0.0, 0.3, 1.0),
        "radius": (0.15, 0.2, 0.25, 0.3),
        "start": ("paper", "low", "line", "high"),
        "k": (2.0, 5.0, 10.0),
    },
    "four": {
        "nu1": (2.0, 3.0, 5.0),
        "dstar": (0.25, 0.4, 0.6),
        "gain": (1.0, 5.0),
        "w_robot": (1.0, 3.0),
        "w_target": (0.3, 1.0),
        "radius": (0.1, 0.12, 0.15),
        "start": ("cluster", "cluster_low", "wall", "diamond"),
        "k": (2.0, 5.0, 10.0),
    },
}

# the shipped / reference settings, always evaluated first by `search`
REFERENCE: dict[str, list[dict[str, Any]]] = {
    "pair": [
        dict(nu1=3.0, dstar=0.4, gain=1.0, w_robot=1.0, w_target=1.0, radius=0.15, start="paper", k=10.0),
    ],
    "four": [
        dict(nu1=3.0, dstar=0.4, gain=1.0, w_robot=1.0, w_target=1.0, radius=0.12, start="cluster", k=2.0),
    ],
}


def nu2_for(nu1: float, dstar: float) -> float:
    """``nu2`` that puts V's minimum at ``d*``: ``V'(d*) = 0 <=> log(nu2 d*) = 1 / (nu1 d*)^2``."""
    return math.exp(1.0 / (nu1 * dstar) ** 2) / dstar


def dstar_for(nu1: float, nu2: float) -> float:
    """Location of V's minimum for ``nu1, nu2`` (bisection on ``log(nu2 d) (nu1 d)^2 = 1``)."""
    lo, hi = 1.0 / nu2, 1e3
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if math.log(nu2 * mid) * (nu1 * mid) ** 2 < 1.0:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def start_config(family: str, name: str, r: float) -> tuple[tuple[float, float], ...]:
    """Nominal obstacle centers for start configuration ``name`` at obstacle radius ``r``.

    Robot at (0, -0.75), target at (0, 0.6) (the fig4/fig5/swarm4 geometry). Spacings grow with ``r`` so
    that every configuration is valid at every radius of the grid.
    """
    g = r + 0.03  # half the center spacing of touching-but-separated neighbours
    if family == "pair":
        x = max(0.2, g)
        configs = {
            "paper": ((-x, -0.1), (x, -0.1)),  # side by side across the line, mid-way (Fig. 4)
            "low": ((-g, -0.4), (g, -0.4)),  # side by side just in front of the robot
            "line": ((0.0, -0.35), (0.0, -0.35 + 2 * g + 0.05)),  # stacked on the robot-target line
            "high": ((-g, 0.25), (g, 0.25)),  # side by side in front of the target
        }
    elif family == "four":
        x, y = max(0.15, g), max(0.2, g)
        configs = {
            "cluster": ((-x, -0.15 - y), (x, -0.15 - y), (-x, -0.15 + y), (x, -0.15 + y)),
            "cluster_low": ((-x, -0.3 - y), (x, -0.3 - y), (-x, -0.3 + y), (x, -0.3 + y)),
            "wall": ((-3 * g, -0.2), (-g, -0.2), (g, -0.2), (3 * g, -0.2)),
            "diamond": ((0.0, -0.45), (-max(0.25, 2 * g), -0.15), (max(0.25, 2 * g), -0.15), (0.0, 0.15)),
        }
    else:
        raise ValueError(f"unknown family {family!r}; choose one of {sorted(FAMILY_SCENARIO)}")
    if name not in configs:
        raise ValueError(f"unknown start {name!r} for family {family!r}; choose one of {sorted(configs)}")
    return configs[name]


@dataclass(frozen=True)
class Setting:
    """One point of the grid."""

    family: str
    nu1: float
    dstar: float
    gain: float
    w_robot: float
    w_target: float
    radius: float
    start: str
    k: float

    @property
    def nu2(self) -> float:
        """``nu2`` from ``nu1`` and ``d*``."""
        return nu2_for(self.nu1, self.dstar)

    def adversary_spec(self) -> str:
        """The swarm adversary spec string of this setting."""
        return (
            f"swarm:nu1={self.nu1:g},nu2={self.nu2:.4g},gain={self.gain:g},"
            f"w_robot={self.w_robot:g},w_target={self.w_target:g}"
        )

    def scenario(self, ratio: float, horizon: int | None = None, jitter: float | None = None) -> Scenario:
        """The family's scenario with this setting's geometry, swarm law, k and ``ratio``."""
        base = make(FAMILY_SCENARIO[self.family])
        m = base.params.m
        ov: dict[str, Any] = dict(
            obstacle_radii=(self.radius,) * m,
            k=self.k,
            speed_ratio=ratio,
            adversary=self.adversary_spec(),
            nominal=True,  # the calibration is about the nominal starts (benchmark 0.2 also samples others)
        )
        if horizon is not None:
            ov["horizon"] = int(horizon)
        if jitter is not None:
            ov["jitter"] = float(jitter)
        sc = base.with_overrides(**ov)
        return dataclasses.replace(sc, obstacles=start_config(self.family, self.start, self.radius))


def is_valid(setting: Setting) -> bool:
    """Is the setting's nominal start a valid world with the robot in the free space?"""
    sc = setting.scenario(2.0)
    p = sc.params
    w = SphereWorld(p.rho0, np.asarray(sc.obstacles)[None], np.asarray(p.obstacle_radii),
                    np.asarray(sc.target)[None], p.target_radius, p.separation, validate=False)  # fmt: skip
    clear = np.linalg.norm(np.asarray(sc.robot) - np.asarray(sc.obstacles), axis=-1) - p.obstacle_radii
    return bool(
        w.is_valid()[0] and w.contains(np.asarray(sc.robot)[None])[0] and clear.min() > 2 * p.separation
    )


def grid(family: str) -> list[Setting]:
    """Every setting of ``family``'s grid whose nominal start is valid."""
    g = GRID[family]
    keys = list(g)
    out = [Setting(family, **dict(zip(keys, vals))) for vals in itertools.product(*g.values())]
    ok = {(s.radius, s.start): is_valid(s) for s in out}
    return [s for s in out if ok[(s.radius, s.start)]]


def sample_settings(family: str, n: int, seed: int) -> list[Setting]:
    """The reference settings first, then a seeded random sample of the grid (``n <= 0``: the whole grid)."""
    refs = [Setting(family, **r) for r in REFERENCE[family]]
    full = [s for s in grid(family) if s not in refs]
    if 0 < n < len(full) + len(refs):
        pick = np.random.default_rng(seed).choice(len(full), size=max(n - len(refs), 0), replace=False)
        full = [full[i] for i in sorted(pick)]
    return refs + full


# ------------------------------------------------------------------------------- per-world swarm law


class PerWorldSwarm(Adversary):
    """The swarm law of :class:`navgame.policies.adversaries.SwarmAdversary` with per-world parameters (B,) each.

    Lets settings that share a :class:`SimParams` (radius, speeds, horizon) and controller (k) run in one
    batch with different swarm laws.
    """

    name = "swarm_per_world"

    def __init__(
        self, nu1: FloatArray, nu2: FloatArray, gain: FloatArray, w_robot: FloatArray, w_target: FloatArray
    ) -> None:
        self.nu1 = np.asarray(nu1, np.float64)
        self.nu2 = np.asarray(nu2, np.float64)
        self.gain = np.asarray(gain, np.float64)
        self.w_robot = np.asarray(w_robot, np.float64)
        self.w_target = np.asarray(w_target, np.float64)

    def act(self, sim: BatchSim) -> FloatArray:
        """``-gain v_max grad_i sum_j w_j V(d_ij / rho0)`` per obstacle (B, m, n)."""
        s = sim.state
        p = sim.params
        o = s.obstacles / p.rho0
        B, m, n = o.shape
        pts = np.concatenate([o, s.robot[:, None, :] / p.rho0, s.target[:, None, :] / p.rho0], axis=1)
        w = np.concatenate([np.ones((B, m)), self.w_robot[:, None], self.w_target[:, None]], axis=1)
        diff = o[:, :, None, :] - pts[:, None, :, :]  # (B, m, m+2, n)
        d = np.sqrt((diff**2).sum(-1))
        mask = np.ones((m, m + 2), bool)
        mask[np.arange(m), np.arange(m)] = False
        d_safe = np.where(mask, np.maximum(d, 1e-9), 1.0)
        nu1 = self.nu1[:, None, None]
        nu2 = self.nu2[:, None, None]
        dV = -2.0 / (nu1**2 * d_safe**3) + 2.0 * np.log(nu2 * d_safe) / d_safe
        coef = np.where(mask, w[:, None, :] * dV / d_safe, 0.0)
        force = -(coef[..., None] * diff).sum(axis=2)
        return self.gain[:, None, None] * p.v_obstacle_max * force


def check_per_world_swarm() -> None:
    """Assert that :class:`PerWorldSwarm` with uniform parameters equals :class:`SwarmAdversary`."""
    s = Setting("four", 3.0, 0.3, 2.0, 1.5, 0.5, 0.12, "cluster", 2.0)
    sc = s.scenario(2.0)
    sim = sc.make_sim()
    seeds = np.arange(5)
    sim.reset(seeds, *sc.sample_start(seeds))
    ref = make_adversary(s.adversary_spec())
    assert isinstance(ref, SwarmAdversary)
    one = np.ones(5)
    mine = PerWorldSwarm(one * ref.nu1, one * ref.nu2, one * ref.gain, one * ref.w_robot, one * ref.w_target)
    np.testing.assert_allclose(mine.act(sim), ref.act(sim), rtol=1e-12, atol=1e-15)


# ------------------------------------------------------------------------------------------ running


@dataclass
class Outcomes:
    """Per (setting, episode): final outcome code and the step at which it ended."""

    outcome: NDArray[np.int8]  # (S, E)
    steps: NDArray[np.int64]  # (S, E)

    def rate(self, code: int, by: int) -> FloatArray:
        """Fraction of episodes per setting that ended with ``code`` at step ``<= by``."""
        return ((self.outcome == code) & (self.steps <= by)).mean(axis=1)

    def count(self, code: int, by: int) -> NDArray[np.int64]:
        """Number of episodes per setting that ended with ``code`` at step ``<= by``."""
        return ((self.outcome == code) & (self.steps <= by)).sum(axis=1)

    def median_steps(self, code: int, by: int) -> FloatArray:
        """Median end step of the episodes that ended with ``code`` by ``by`` (nan if none)."""
        ok = (self.outcome == code) & (self.steps <= by)
        return np.array([np.median(st[o]) if o.any() else math.nan for st, o in zip(self.steps, ok)])


def run_batch(
    settings: Sequence[Setting],
    ratio: float,
    horizon: int,
    seeds: NDArray[np.int64],
    jitter: float | None = None,
) -> Outcomes:
    """Run every setting (same family, radius, k) on every seed at ``ratio`` for ``horizon`` steps, one batch."""
    if len({(s.family, s.radius, s.k) for s in settings}) != 1:
        raise ValueError("run_batch needs settings that share family, radius and k")
    S, E = len(settings), len(seeds)
    scens = [s.scenario(ratio, horizon, jitter) for s in settings]
    starts = [sc.sample_start(seeds) for sc in scens]
    robot = np.concatenate([st[0] for st in starts])
    obst = np.concatenate([st[1] for st in starts])
    targ = np.concatenate([st[2] for st in starts])
    all_seeds = np.tile(seeds, S)

    def per(attr: str) -> FloatArray:
        return np.repeat([float(getattr(make_adversary(s.adversary_spec()), attr)) for s in settings], E)

    adv = PerWorldSwarm(per("nu1"), per("nu2"), per("gain"), per("w_robot"), per("w_target"))
    ep = rollout(scens[0], None, adv, all_seeds, starts=(robot, obst, targ))
    return Outcomes(ep.outcome.reshape(S, E).copy(), ep.steps.reshape(S, E).copy())


FIELDS = [
    "stage", "family", "nu1", "nu2", "dstar", "gain", "w_robot", "w_target", "radius", "start", "k",
    "jitter", "episodes", "horizon",
    "cap3_H", "col3_H", "cap2_H", "col2_H", "to2_H", "cap2_2H", "col2_2H", "to2_2H", "score",
    "med_cap_steps3", "med_cap_steps2", "seconds",
]  # fmt: skip


def evaluate(
    settings: Sequence[Setting],
    episodes: int,
    seed0: int,
    stage: str,
    jitter: float | None = None,
    time_budget: float = math.inf,
    log: Any = print,
) -> list[dict[str, Any]]:
    """Evaluate ``settings`` (grouped by family, radius, k into batches); one CSV row per setting."""
    seeds = np.arange(seed0, seed0 + episodes, dtype=np.int64)
    groups: dict[tuple[str, float, float], list[Setting]] = {}
    for s in settings:
        groups.setdefault((s.family, s.radius, s.k), []).append(s)
    rows: list[dict[str, Any]] = []
    t_start = time.perf_counter()
    for (family, radius, k), group in groups.items():
        if time.perf_counter() - t_start > time_budget:
            log(f"time budget reached: {len(rows)} of {len(settings)} settings evaluated")
            break
        t0 = time.perf_counter()
        base = group[0].scenario(2.0, jitter=jitter)
        H = base.params.horizon
        out3 = run_batch(group, 3.0, H, seeds, jitter)
        out2 = run_batch(group, 2.0, 2 * H, seeds, jitter)
        dt = (time.perf_counter() - t0) / len(group)
        cap3, col3 = out3.rate(CAPTURE, H), out3.rate(COLLISION, H)
        cap2h, col2h = out2.rate(CAPTURE, H), out2.rate(COLLISION, H)
        cap2, col2 = out2.rate(CAPTURE, 2 * H), out2.rate(COLLISION, 2 * H)
        med3, med2 = out3.median_steps(CAPTURE, H), out2.median_steps(CAPTURE, 2 * H)
        for i, s in enumerate(group):
            rows.append(
                dict(
                    stage=stage,
                    family=family,
                    nu1=s.nu1,
                    nu2=round(s.nu2, 4),
                    dstar=s.dstar,
                    gain=s.gain,
                    w_robot=s.w_robot,
                    w_target=s.w_target,
                    radius=radius,
                    start=s.start,
                    k=k,
                    jitter=base.jitter,
                    episodes=episodes,
                    horizon=H,
                    cap3_H=cap3[i],
                    col3_H=col3[i],
                    cap2_H=cap2h[i],
                    col2_H=col2h[i],
                    to2_H=1 - cap2h[i] - col2h[i],
                    cap2_2H=cap2[i],
                    col2_2H=col2[i],
                    to2_2H=1 - cap2[i] - col2[i],
                    score=cap3[i] - cap2[i] - col2[i],
                    med_cap_steps3=med3[i],
                    med_cap_steps2=med2[i],
                    seconds=round(dt, 3),
                )  # fmt: skip
            )
        best = max(rows[-len(group) :], key=lambda r: r["score"])
        log(
            f"{family} r={radius:g} k={k:g}: {len(group)} settings x {episodes} ep in "
            f"{dt * len(group):.1f}s; best score {best['score']:+.2f} "
            f"(cap3 {best['cap3_H']:.2f}, cap2@2H {best['cap2_2H']:.2f}, {best['start']}, "
            f"nu1={best['nu1']:g} d*={best['dstar']:g} gain={best['gain']:g} "
            f"w_r={best['w_robot']:g} w_t={best['w_target']:g})"
        )
    return rows


def write_csv(rows: Iterable[dict[str, Any]], path: Path, append: bool = False) -> None:
    """Write (or append) rows to ``path`` with the :data:`FIELDS` header."""
    path.parent.mkdir(parents=True, exist_ok=True)
    new = not (append and path.exists())
    with path.open("w" if new else "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in r.items()})


def read_csv(path: Path) -> list[dict[str, Any]]:
    """Rows of a results CSV, numbers parsed."""
    with path.open() as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k, v in r.items():
            if k not in ("stage", "family", "start"):
                r[k] = float(v)
    return rows


def setting_of(row: dict[str, Any]) -> Setting:
    """The :class:`Setting` of a CSV row."""
    return Setting(
        str(row["family"]), float(row["nu1"]), float(row["dstar"]), float(row["gain"]),
        float(row["w_robot"]), float(row["w_target"]), float(row["radius"]), str(row["start"]),
        float(row["k"]),
    )  # fmt: skip


def print_table(rows: Sequence[dict[str, Any]], top: int = 10, file: Any = sys.stdout) -> None:
    """The ``top`` rows by score as a fixed-width table."""
    cols = ["family", "start", "radius", "k", "nu1", "dstar", "nu2", "gain", "w_robot", "w_target",
            "episodes", "cap3_H", "cap2_H", "cap2_2H", "col2_2H", "score"]  # fmt: skip
    print(" ".join(f"{c:>8}" for c in cols), file=file)
    for r in sorted(rows, key=lambda r: -r["score"])[:top]:
        cells = [f"{r[c]:>8.3g}" if isinstance(r[c], float) else f"{r[c]!s:>8}" for c in cols]
        print(" ".join(cells), file=file)


# ------------------------------------------------------------------------------------ the defaults


def run_scenario(
    sc: Scenario, episodes: int, seed0: int, horizon_mult: int = 1
) -> tuple[dict[str, int], float]:
    """Outcome counts of the scenario's own adversary and controller; returns (counts, median capture step)."""
    sc = sc.with_overrides(horizon=sc.params.horizon * horizon_mult, nominal=True)  # the calibrated starts
    seeds = np.arange(seed0, seed0 + episodes, dtype=np.int64)
    ep = rollout(sc, None, None, seeds)
    o = ep.outcome
    caps = ep.steps[o == CAPTURE]
    counts = {"capture": int((o == CAPTURE).sum()), "collision": int((o == COLLISION).sum())}
    counts["timeout"] = episodes - counts["capture"] - counts["collision"]
    return counts, float(np.median(caps)) if caps.size else math.nan


def check_defaults(
    episodes: int,
    seed0: int,
    jitters: Sequence[float],
    ratios: Sequence[float],
    ks: Sequence[float],
    parts: Sequence[str] = ("outcomes", "jitter", "k"),
) -> None:
    """Print the shipped scenarios' outcomes at ratios 2 and 3 (H, 2H, 4H) and swarm4's robustness.

    Robustness tables give ``captures/collisions`` of ``episodes`` by jitter x ratio and by k x ratio; ratios
    <= 2 run to 2H (a block must hold at twice the horizon), the others to H.
    """
    print(f"shipped defaults, {episodes} episodes each (seeds {seed0}..{seed0 + episodes - 1})")
    if "outcomes" in parts:
        outcome_table(episodes, seed0)
    if "jitter" in parts:
        robustness_table(
            episodes, seed0, "by start jitter (units of rho0)", "jitter", jitters, ratios, "jitter"
        )
    if "k" in parts:
        robustness_table(episodes, seed0, "by the robot's k", "k", ks, ratios, "k")


def outcome_table(episodes: int, seed0: int) -> None:
    """fig4, fig5, swarm4 at ratios 2 (H, 2H, 4H) and 3 (H, 2H): outcome counts and median capture step."""
    print(f"{'scenario':>8} {'ratio':>5} {'horizon':>7} {'capture':>8} {'collision':>9} {'timeout':>7} "
          f"{'median capture step':>20}")  # fmt: skip
    for name in ("fig4", "fig5", "swarm4"):
        for ratio in (2.0, 3.0):
            for mult in (1, 2, 4) if ratio == 2.0 else (1, 2):
                sc = make(name, speed_ratio=ratio)
                c, med = run_scenario(sc, episodes, seed0, mult)
                print(f"{name:>8} {ratio:>5g} {mult:>5d}xH {c['capture']:>8d} {c['collision']:>9d} "
                      f"{c['timeout']:>7d} {med:>20.0f}", flush=True)  # fmt: skip


def robustness_table(
    episodes: int,
    seed0: int,
    title: str,
    label: str,
    values: Sequence[float],
    ratios: Sequence[float],
    key: str,
) -> None:
    """swarm4 captures/collisions with override ``key`` set to each of ``values``, at each ratio."""
    print(f"\nswarm4 robustness, {title}: captures/collisions of {episodes} (ratio <= 2 at 2H, else H)")
    print(f"{label:>6} " + " ".join(f"{'r=' + format(r, 'g'):>8}" for r in ratios))
    for v in values:
        cells = []
        for ratio in ratios:
            sc = make("swarm4", speed_ratio=ratio, **{key: v})
            c, _ = run_scenario(sc, episodes, seed0, 2 if ratio <= 2.0 else 1)
            cells.append(f"{c['capture']:>4d}/{c['collision']:<3d}")
        print(f"{v:>6g} " + " ".join(cells), flush=True)


def summarize(rows: Sequence[dict[str, Any]], file: Any = sys.stdout) -> None:
    """Per family and k: settings searched, how many block at ratio 2 (2H), how many also pass at ratio 3."""
    print(
        f"{'family':>6} {'k':>4} {'settings':>8} {'any r2 block':>12} {'r2 block>=50%':>13} "
        f"{'...and r3 cap>=90%':>18} {'score>=0.9':>10} {'max score':>9}",
        file=file,
    )
    for fam in dict.fromkeys(r["family"] for r in rows):
        for k in sorted({r["k"] for r in rows if r["family"] == fam}):
            rs = [r for r in rows if r["family"] == fam and r["k"] == k]
            blk = [r for r in rs if r["to2_2H"] >= 0.5]
            print(
                f"{fam:>6} {k:>4g} {len(rs):>8d} {sum(r['to2_2H'] > 0 for r in rs):>12d} {len(blk):>13d} "
                f"{sum(r['cap3_H'] >= 0.9 for r in blk):>18d} {sum(r['score'] >= 0.9 for r in rs):>10d} "
                f"{max(r['score'] for r in rs):>9.3g}",
                file=file,
            )


# ---------------------------------------------------------------------------------------------- CLI


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("search", help="stage 1: evaluate a seeded sample of a family's grid")
    s.add_argument("--family", choices=sorted(FAMILY_SCENARIO), required=True)
    s.add_argument("--n-settings", type=int, default=200, help="sample size (<= 0: the whole grid)")
    s.add_argument("--sample-seed", type=int, default=0)
    s.add_argument("--part", type=str, default="1/1", help="I/N: evaluate the I-th of N slices of the sample")
    s.add_argument("--episodes", type=int, default=16)
    s.add_argument("--seed0", type=int, default=0, help="episode seeds seed0 .. seed0+episodes-1")
    s.add_argument("--time-budget", type=float, default=170.0, help="seconds; stop starting new batches")
    s.add_argument("--out", type=Path, default=Path("runs/calibration/search.csv"))
    s.add_argument("--append", action="store_true")
    s.add_argument(
        "--resume", action="store_true", help="skip settings already in --out and append (after a time-out)"
    )
    v = sub.add_parser("verify", help="stage 2: re-run the best settings of a CSV on fresh seeds")
    v.add_argument("csv", type=Path, nargs="+")
    v.add_argument("--family", choices=sorted(FAMILY_SCENARIO), default=None)
    v.add_argument("--top", type=int, default=8)
    v.add_argument("--episodes", type=int, default=64)
    v.add_argument("--seed0", type=int, default=10_000)
    v.add_argument("--time-budget", type=float, default=170.0)
    v.add_argument("--out", type=Path, default=Path("runs/calibration/verify.csv"))
    v.add_argument("--append", action="store_true")
    d = sub.add_parser("defaults", help="the shipped fig4/fig5/swarm4 at H, 2H, 4H and swarm4's robustness")
    d.add_argument("--episodes", type=int, default=128)
    d.add_argument("--seed0", type=int, default=20_000)
    d.add_argument("--jitters", type=float, nargs="+", default=[0.0, 0.01, 0.03, 0.05, 0.08])
    d.add_argument(
        "--speed-ratios",
        "--ratios",
        dest="ratios",
        type=float,
        nargs="+",
        default=[1.5, 2.0, 2.25, 2.5, 2.75, 3.0, 4.0],
    )
    d.add_argument("--ks", type=float, nargs="+", default=[1.5, 2.0, 3.0, 5.0, 10.0])
    d.add_argument(
        "--parts",
        nargs="+",
        choices=["outcomes", "jitter", "k"],
        default=["outcomes", "jitter", "k"],
        help="which tables to print (split them over runs to keep each short)",
    )
    m = sub.add_parser("summary", help="counts by family and k; optionally a compact CSV for docs/")
    m.add_argument("search_csv", type=Path, nargs="+", help="stage-1 CSVs")
    m.add_argument("--verify", type=Path, nargs="*", default=[], help="stage-2 CSVs (kept whole)")
    m.add_argument("--compact-out", type=Path, default=None, help="verify rows + search rows with score > 0")
    t = sub.add_parser("table", help="print the best rows of result CSVs")
    t.add_argument("csv", type=Path, nargs="+")
    t.add_argument("--top", type=int, default=15)
    t.add_argument("--family", choices=sorted(FAMILY_SCENARIO), default=None)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    args = build_parser().parse_args(argv)
    if args.cmd == "defaults":
        check_defaults(args.episodes, args.seed0, args.jitters, args.ratios, args.ks, args.parts)
        return 0
    if args.cmd == "summary":
        rows = [r for f in args.search_csv for r in read_csv(f)]
        summarize(rows)
        if args.compact_out is not None:
            ver = [r for f in args.verify for r in read_csv(f)]
            keep = ver + sorted((r for r in rows if r["score"] > 0), key=lambda r: -r["score"])
            write_csv(keep, args.compact_out)
            print(f"{len(keep)} rows -> {args.compact_out}")
        return 0
    if args.cmd == "table":
        rows = [r for f in args.csv for r in read_csv(f) if args.family in (None, r["family"])]
        print_table(rows, args.top)
        return 0
    check_per_world_swarm()
    if args.cmd == "search":
        i, n = (int(x) for x in args.part.split("/"))
        settings = sample_settings(args.family, args.n_settings, args.sample_seed)
        settings = settings[i - 1 :: n]
        if args.resume and args.out.exists():
            done = {setting_of(r) for r in read_csv(args.out)}
            settings = [st for st in settings if st not in done]
            args.append = True
        print(f"{args.family}: {len(settings)} settings (part {args.part}), {args.episodes} episodes each")
        rows = evaluate(settings, args.episodes, args.seed0, "search", time_budget=args.time_budget)
    else:
        prev = [r for f in args.csv for r in read_csv(f) if args.family in (None, r["family"])]
        prev.sort(key=lambda r: -r["score"])
        settings = list(dict.fromkeys(setting_of(r) for r in prev))[: args.top]
        print(f"verifying {len(settings)} settings on seeds {args.seed0}.. with {args.episodes} episodes")
        rows = evaluate(settings, args.episodes, args.seed0, "verify", time_budget=args.time_budget)
    write_csv(rows, args.out, args.append)
    print(f"\n{len(rows)} rows -> {args.out}; best:")
    print_table(rows, 10)
    return 0


if __name__ == "__main__":
    sys.exit(main())
