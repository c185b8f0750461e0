"""Calibrate ``fig3`` (the paper's Fig. 3): which geometry makes the robot back off from a closing gap at least
once and then pass when the gap reopens, and reach the moving target?

The paper gives no numbers for Fig. 3: two obstacles on the horizontal diameter oscillate back and forth in
antiphase ("the same frequency and speed and varying distance between them"), the target circles in the upper
half, the robot starts at the bottom. It "attempts at first to pass in between", "the gap closes ... and the
robot fails to pass through in two consecutive attempts and backtracks", then "with the right timing a gap
opens" and it passes and reaches the target.

The benchmark's rule is kept: the robot's speed cap is 0.3 rho0/s and the obstacles' cap is v_robot / 3 = 0.1
rho0/s (``fig3`` is at speed ratio 3); the target circles at 0.05 rho0/s. The search is a grid over

* ``radius``: the two obstacles' radius (rho0),
* ``half``: the obstacles' nominal centres ``(-half, 0)``, ``(half, 0)``,
* ``amp``: the oscillation amplitude (``oscillate:amplitude=...``; ``omega = speed * v_obstacle_max / amp``),
* ``speed``: the oscillation speed as a fraction of the cap (``oscillate:speed=...``),
* ``start_y``: the robot's start ``(0, start_y)``,
* ``k``: the navigation function's k,

with the target at the nominal ``(0.15, 0.6)`` circling ``(0, 0.6)``. Each setting runs the nominal start (seed
``-1`` in the table: no jitter) and ``--seeds`` jittered starts (``Scenario.sample_start``, jitter 0.03 rho0),
all of one setting in one :class:`navgame.sim.BatchSim`. Per episode it measures

* ``capture`` and its time,
* ``backtracks``: the number of intervals of at least ``--min-back`` seconds (0.5) before the capture during
  which the robot's distance to the target surface rises (steps with a rise, joined across dips shorter than
  0.1 s), and the longest such interval,
* ``gap``: the smallest distance between the two obstacles' surfaces during the episode.

A setting is *paper-like* in an episode when it captures within the horizon with at least one backtrack and
no collision. The score is the fraction of paper-like episodes (the nominal one counted like the others), with
ties broken towards two backtracks (the paper's count) and earlier captures.

Examples::

    python studies/calibrate_fig3.py search --seeds 5            # the grid, table on stdout
    python studies/calibrate_fig3.py search --seeds 5 --doc docs/calibration_fig3.md
    python studies/calibrate_fig3.py check                        # the shipped fig3, 16 seeds
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from navgame.game.rollout import rollout
from navgame.game.scenarios import Scenario, make
from navgame.sim import BatchSim
from navgame.viz.render import rising_intervals

FloatArray = NDArray[np.float64]

GRID: dict[str, Sequence[float]] = {
    "radius": (0.2, 0.25, 0.3),
    "half": (0.4, 0.45, 0.5, 0.55),
    "amp": (0.15, 0.2, 0.25, 0.3),
    "speed": (0.5, 0.75, 1.0),
    "start_y": (-0.9, -0.75, -0.6),
    "k": (2.0, 3.0, 4.0, 6.0, 10.0),
}
"""The grid searched (every combination with a valid nominal start)."""

MIN_BACK = 0.5
"""Shortest rise of the distance to the target (s) that counts as a backtrack."""
JOIN = 0.1
"""Rises separated by dips shorter than this (s) are one backtrack."""
RETREAT = 0.1
"""A visible back-off: the robot's height (y, towards the target's half) drops by at least this (rho0) below
its running maximum before the capture."""


@dataclass(frozen=True)
class Setting:
    radius: float
    half: float
    amp: float
    speed: float
    start_y: float
    k: float

    def scenario(self, base: Scenario | None = None) -> Scenario:
        """``fig3`` with this setting (the benchmark's speeds unchanged)."""
        sc = base if base is not None else make("fig3")
        params = sc.params.replace(obstacle_radii=(self.radius, self.radius))
        return replace(
            sc,
            params=params,
            adversary=f"oscillate:amplitude={self.amp:g},speed={self.speed:g}",
            controller=f"navfn:k={self.k:g}",
            robot=(0.0, self.start_y),
            obstacles=((-self.half, 0.0), (self.half, 0.0)),
        )

    def valid(self) -> bool:
        """Nominal start valid: obstacles apart and inside, the robot clear of them."""
        sep = 0.02
        return 2 * self.half - 2 * self.radius > sep and self.half + self.radius < 1 - sep


@dataclass(frozen=True)
class Episode:
    seed: int
    captured: bool
    collided: bool
    capture_time: float
    backtracks: int
    longest_back: float
    min_gap: float
    between: bool
    retreat: float

    @property
    def paper_like(self) -> bool:
        return self.captured and not self.collided and self.backtracks >= 1 and self.between

    @property
    def visible(self) -> bool:
        """Paper-like with a visible back-off (:data:`RETREAT`)."""
        return self.paper_like and self.retreat >= RETREAT


def backtracks(t: FloatArray, dist: FloatArray, end: float, min_back: float = MIN_BACK) -> list[float]:
    """Durations of the intervals before ``end`` during which ``dist`` rises for at least ``min_back`` s
    (rising steps joined across dips shorter than :data:`JOIN`)."""
    keep = t <= end
    return rising_intervals(t[keep], dist[keep], min_back, JOIN)


def run_setting(sc: Scenario, seeds: Sequence[int], min_back: float = MIN_BACK) -> list[Episode]:
    """Episodes of ``sc`` on ``seeds`` (``-1``: the nominal start, unjittered), one batch."""
    seeds = list(seeds)
    nominal = -1 in seeds
    # the nominal start is seed -1 with jitter 0: run it in its own batch of one
    out: list[Episode] = []
    if nominal:
        out += _run_batch(replace(sc, jitter=0.0), [0], min_back, label=[-1])
    rest = [s for s in seeds if s != -1]
    if rest:
        out += _run_batch(sc, rest, min_back, label=rest)
    return out


def _run_batch(sc: Scenario, seeds: list[int], min_back: float, label: list[int]) -> list[Episode]:
    ts: list[FloatArray] = []
    dists: list[FloatArray] = []
    gaps: list[FloatArray] = []
    xs: list[FloatArray] = []
    rt = sc.params.target_radius
    radii = np.asarray(sc.params.obstacle_radii)

    def on_step(sim: BatchSim) -> None:
        s = sim.state
        ts.append(s.t.copy())
        dists.append(np.linalg.norm(s.robot - s.target, axis=-1) - rt)
        gaps.append(np.linalg.norm(s.obstacles[:, 0] - s.obstacles[:, 1], axis=-1) - radii.sum())
        xs.append(np.stack([s.robot[:, 0], s.robot[:, 1], s.obstacles[:, 0, 0], s.obstacles[:, 1, 0]], -1))

    ep = rollout(sc, None, None, seeds, on_step=on_step)
    T, D, G, X = np.array(ts), np.array(dists), np.array(gaps), np.array(xs)
    res = []
    for b, lab in enumerate(label):
        captured = int(ep.outcome[b]) == 1
        end = float(ep.t[b]) if captured else float(T[-1, b])
        backs = backtracks(T[:, b], D[:, b], end, min_back)
        res.append(
            Episode(
                seed=lab,
                captured=captured,
                collided=int(ep.outcome[b]) == 2,
                capture_time=float(ep.t[b]) if captured else float("nan"),
                backtracks=len(backs),
                longest_back=max(backs, default=0.0),
                min_gap=float(G[T[:, b] <= end, b].min()),
                between=_crossed_between(X[:, b]),
                retreat=_retreat(X[T[:, b] <= end, b, 1]),
            )
        )
    return res


def _retreat(y: FloatArray) -> float:
    """The largest drop of the robot's height below its running maximum."""
    return float(np.max(np.maximum.accumulate(y) - y)) if y.size else 0.0


def _crossed_between(x: FloatArray) -> bool:
    """Whether the robot's last upward crossing of the obstacles' line (y = 0) is between their centres
    (``x`` rows: robot x, robot y, obstacle 0 x, obstacle 1 x)."""
    up = np.flatnonzero((x[:-1, 1] < 0) & (x[1:, 1] >= 0))
    if up.size == 0:
        return False
    i = int(up[-1])
    lo, hi = sorted((float(x[i, 2]), float(x[i, 3])))
    return lo < float(x[i, 0]) < hi


@dataclass(frozen=True)
class Row:
    setting: Setting
    episodes: list[Episode]

    @property
    def score(self) -> float:
        return float(np.mean([e.paper_like for e in self.episodes]))

    @property
    def nominal(self) -> Episode | None:
        return next((e for e in self.episodes if e.seed == -1), None)

    def key(self) -> tuple[float, ...]:
        two = np.mean([e.paper_like and e.backtracks >= 2 for e in self.episodes])
        ct = (
            np.nanmean([e.capture_time for e in self.episodes])
            if any(e.captured for e in self.episodes)
            else 1e9
        )
        nom = self.nominal
        vis = np.mean([e.visible for e in self.episodes])
        return (-self.score, -float(vis), -float(nom is not None and nom.visible), -float(two), float(ct))

    def cells(self) -> list[str]:
        s, eps = self.setting, self.episodes
        nom = self.nominal
        cap = np.mean([e.captured for e in eps])
        col = np.mean([e.collided for e in eps])
        nb = np.mean([e.backtracks for e in eps])
        btw = np.mean([e.between for e in eps])
        two = np.mean([e.paper_like and e.backtracks >= 2 for e in eps])
        vis = np.mean([e.visible for e in eps])
        ct = [e.capture_time for e in eps if e.captured]
        return [
            f"{s.radius:g}", f"{s.half:g}", f"{s.amp:g}", f"{s.speed:g}", f"{s.start_y:g}", f"{s.k:g}",
            f"{self.score:.2f}", f"{cap:.2f}", f"{col:.2f}", f"{btw:.2f}", f"{vis:.2f}", f"{nb:.1f}", f"{two:.2f}",
            f"{np.median(ct):.1f}" if ct else "-",
            f"{min(e.min_gap for e in eps):.3f}",
            (f"{'yes' if nom.paper_like else 'no'} ({nom.backtracks}, {nom.retreat:.2f}, "
             f"{nom.capture_time:.1f} s)" if nom is not None else "-"),
        ]  # fmt: skip


HEADER = ["radius", "half", "amp", "speed", "start_y", "k", "score", "capture", "collision", "between", "visible back-off",
          "backtracks (mean)", "paper-like with >= 2",
          "t_capture (median, s)", "min gap", "nominal: paper-like (backtracks, retreat, t)"]  # fmt: skip


def table(rows: Sequence[Row]) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(r.cells()) + " |" for r in rows]
    return "\n".join(lines)


def search(grid: dict[str, Sequence[float]], seeds: list[int], min_back: float) -> list[Row]:
    base = make("fig3")
    settings = [Setting(*v) for v in itertools.product(*(grid[k] for k in Setting.__dataclass_fields__))]
    settings = [s for s in settings if s.valid()]
    rows = []
    t0 = time.perf_counter()
    for i, s in enumerate(settings):
        rows.append(Row(s, run_setting(s.scenario(base), seeds, min_back)))
        if (i + 1) % 8 == 0:
            print(f"  {i + 1}/{len(settings)} settings, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    rows.sort(key=Row.key)
    return rows


def shipped() -> Setting:
    """The setting of the shipped ``fig3`` (read back from the scenario)."""
    sc = make("fig3")
    from navgame import registry

    _n, _a, opts = registry.parse_spec(sc.adversary)
    assert sc.robot is not None and sc.obstacles is not None
    return Setting(
        radius=sc.params.obstacle_radii[0], half=abs(sc.obstacles[0][0]), amp=float(opts.get("amplitude", 0.2)),
        speed=float(opts.get("speed", 1.0)), start_y=sc.robot[1], k=sc.k,
    )  # fmt: skip


def check_text(seeds: int, min_back: float = MIN_BACK) -> str:
    """The shipped ``fig3`` on the nominal start and ``seeds`` jittered ones: a summary row and one per episode."""
    row = Row(shipped(), run_setting(make("fig3"), [-1, *range(seeds)], min_back))
    lines = [table([row]), "", "| seed | capture | t_capture (s) | backtracks | longest (s) | retreat (rho0) | "
             "between | min gap |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for e in row.episodes:
        lines.append(
            f"| {'nominal' if e.seed == -1 else e.seed} | {'yes' if e.captured else 'no'} | "
            f"{e.capture_time:.2f} | {e.backtracks} | {e.longest_back:.2f} | {e.retreat:.2f} | "
            f"{'yes' if e.between else 'no'} | {e.min_gap:.3f} |"
        )
    return "\n".join(lines)


DOC_HEAD = """# Calibrating Fig. 3 (`fig3`)

The paper (Section 5) describes Fig. 3 only qualitatively: two obstacles on the horizontal diameter oscillate
in antiphase, the target circles in the upper half, the robot starts at the bottom, tries to pass between
the obstacles, "the gap closes ... the robot fails to pass through in two consecutive attempts and
backtracks", then "with the right timing a gap opens" and it passes and reaches the target. No radii,
amplitudes, speeds, starts or k are given.

Before this calibration `fig3` (radii 0.2 at x = +-0.45, amplitude 0.2, k = 10, robot at (0, -0.8)) never
closed the gap (smallest gap 0.089-0.1 rho0): the robot went straight through and captured after about 5 s at
full speed, with no backtrack on seeds 0-5.

## Method

`studies/calibrate_fig3.py search --seeds {seeds} --verify {verify} --verify-seeds {vseeds} --doc
docs/calibration_fig3.md` (this file is its output). The benchmark's rule is kept: robot speed cap 0.3
rho0/s, obstacles' cap v_robot / 3 = 0.1 rho0/s (speed ratio 3), target circling (0, 0.6) at 0.05 rho0/s from
(0.15, 0.6), dt = 0.05 s, horizon 1200 steps (60 s), separation 0.02. The grid:

{grid}

Per setting: the nominal start (`nominal` / seed -1, unjittered) and jittered starts (jitter 0.03 rho0,
`Scenario.sample_start`). Per episode:

* **backtracks**: intervals of at least {min_back} s before the capture during which the robot's distance to
  the target's surface rises (rises joined across dips shorter than 0.1 s) - the test's criterion;
* **between**: the robot's last upward crossing of the obstacles' line (y = 0) is between their centres
  (it passes through the gap, not around an obstacle);
* **retreat**: the largest drop of the robot's height below its running maximum (a *visible* back-off is
  one of at least {retreat} rho0);
* **min gap**: the smallest distance between the two obstacles' surfaces (0.02 = closed: the obstacles are
  kept `separation` apart).

An episode is **paper-like** when it captures without a collision, with at least one backtrack, passing
between the obstacles. Settings are ranked by the fraction of paper-like episodes (`score`), then by the
fraction with a visible back-off, the nominal start's, the fraction with two or more backtracks (the paper's
count) and the capture time. Stage 2 re-runs the best of stage 1 on fresh seeds; its first row is chosen.

"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("search", help="run the grid and print the table (best first)")
    s.add_argument("--seeds", type=int, default=5, help="jittered seeds per setting besides the nominal one")
    s.add_argument("--top", type=int, default=25, help="rows of the stage-1 table")
    s.add_argument("--min-back", type=float, default=MIN_BACK)
    s.add_argument("--verify", type=int, default=15, help="re-run the best this many settings on fresh seeds")
    s.add_argument("--verify-seeds", type=int, default=16, help="fresh jittered seeds (100, 101, ...) each")
    s.add_argument("--doc", default=None, help="also write the calibration document (markdown) here")
    c = sub.add_parser("check", help="the shipped fig3 on the nominal start and --seeds jittered seeds")
    c.add_argument("--seeds", type=int, default=16)
    c.add_argument("--min-back", type=float, default=MIN_BACK)
    args = ap.parse_args(argv)
    if args.cmd == "check":
        print(check_text(args.seeds, args.min_back))
        return 0
    t0 = time.perf_counter()
    n_settings = sum(Setting(*v).valid() for v in itertools.product(*GRID.values()))
    rows = search(GRID, [-1, *range(args.seeds)], args.min_back)
    text = (
        f"## Stage 1: {n_settings} settings, nominal start + seeds 0-{args.seeds - 1} (best {args.top})\n\n"
    )
    text += table(rows[: args.top])
    fresh = [-1, *range(100, 100 + args.verify_seeds)]
    base = make("fig3")
    ver = sorted(
        (Row(r.setting, run_setting(r.setting.scenario(base), fresh, args.min_back)) for r in rows[: args.verify]),
        key=Row.key,
    )  # fmt: skip
    text += f"\n\n## Stage 2: the best {args.verify}, nominal start + fresh seeds 100-{99 + args.verify_seeds}\n\n"
    text += table(ver)
    best = ver[0].setting
    ship = shipped()
    text += (
        f"\n\n## Chosen setting\n\nradius {best.radius:g}, centres (+-{best.half:g}, 0), "
        f"`oscillate:amplitude={best.amp:g},speed={best.speed:g}`, robot at (0, {best.start_y:g}), "
        f"`navfn:k={best.k:g}`. The shipped `fig3` "
        + ("is this setting." if ship == best else f"differs: {ship}.")
        + f"\n\n## The shipped fig3, nominal start + seeds 0-15\n\n{check_text(16, args.min_back)}\n"
    )
    text += f"\n(search time {time.perf_counter() - t0:.0f} s on one core)\n"
    print(text)
    if args.doc:
        grid = "\n".join(f"* `{k}`: {', '.join(f'{v:g}' for v in vals)}" for k, vals in GRID.items())
        head = DOC_HEAD.format(seeds=args.seeds, verify=args.verify, vseeds=args.verify_seeds, grid=grid,
                               min_back=args.min_back, retreat=RETREAT)  # fmt: skip
        Path(args.doc).write_text(head + text)
        print(f"wrote {args.doc}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
