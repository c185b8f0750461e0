"""Falsification search: per start, a plan of the obstacles that blocks the robot, certified and replayable.

The method of falsification tools for cyber-physical systems (S-TaLiRo, Breach, VerifAI): treat the closed
loop as a black box, search the adversary's *plan* per start for a counterexample (here: the robot not
captured), score every candidate on an exact forecast of the game, and report only counterexamples that
replay. It complements the portfolio (:mod:`navgame.policies.portfolio`), which switches whole feedback
strategies: the plans here can hold a fine feedback formation *and* park, which is how **static traps** are
built (the obstacles move for a while, then stand still where they make a spurious minimum of phi around the
robot), and every obstacle may follow a different strategy for a different time.

**Plans.** Obstacle ``j`` plays the velocity that strategy ``s_j`` (one of ``members``, registered scripted
strategies) gives it for the first ``T_j`` s of the episode, then stands still for good: ``2m`` numbers per
world. The members' formations are the seeds, so the plans include every member played alone (``T_j`` at the
horizon) and parked at any time.

**Search** (per world, batched: every candidate of every planned world is one world of a single
:class:`navgame.sim.BatchSim`, an exact copy of the start made by :meth:`BatchSim.replicate`, stepped by one
kernel call per step). Generation 0 is the grid: every member for every obstacle, parked at each of ``times``
(and never). Each of ``iters`` generations keeps the ``elite`` best plans so far and fills ``population``
candidates with mutations of them (each obstacle's park time scaled by a log-normal factor, or its strategy
swapped for another elite's): an evolution strategy with elitism, chosen over a single-Gaussian
cross-entropy method because the plans are partly discrete and the landscape multimodal (different starts
are trapped by different formations, and the mean of two traps is none). A candidate scores its capture time
if the forecast captures within ``lookahead`` s, else ``lookahead`` plus ``wd`` times the robot's final
distance to the target surface; a forecast whose obstacles are all parked and whose robot has rested for a
second is stopped early (only drift can change it, and the certification checks that).

**Certification.** The best ``certify`` non-captured plans of a world are forecast in turn from the start to
the episode's horizon on a copy of the game itself (:func:`copy.deepcopy` of the simulator, as the portfolio
does): a plan is a **certified block** when that forecast does not end in a capture, and it is then what
the world plays, so the episode is, bit for bit, the forecast. :attr:`Falsify.records` lists the certified
blocks (the world's seed, speed caps, controller and plan) and ``store=PATH`` appends them to a JSON-lines
file that the ``replay`` adversary plays back, e.g. ``navgame render swarm4 --seed SEED --speed-ratio R
--adversary replay:file=PATH``. A world without a certified block plays its best plan.

Planning happens once per episode, at its first step (a VecEnv's per-world reset re-plans that world), so
the search needs the members to be memoryless (every scripted strategy but ``trap``, ``snare`` and the
portfolios). Deterministic; no randomness but the search's own, keyed by the world's seed.

==================  =====================================  ======================================================
parameter           default                                meaning
==================  =====================================  ======================================================
members             "intercept+cage+cupguard+widecup+      '+'-separated memoryless strategies an obstacle may
                    hugguard+shieldcup"                    follow before it parks (one option each allowed:
                                                           ``cage:gap_margin=0.02``)
times               "1+2+4+8"                              park times (s) of generation 0 (with "never")
iters               2                                      generations after the grid (>= 0)
population          16                                     candidates per later generation (>= 2)
elite               8                                      plans kept per generation (>= 1)
lookahead           30.0                                   forecast window of the search (s; at most the horizon)
wd                  1.0                                    weight of the final distance in a score (s per rho0)
certify             3                                      plans certified per world, best first (>= 1)
store               ""                                     append certified blocks to this JSON-lines file
==================  =====================================  ======================================================

Cost per planned world: ``len(members) * (len(times) + 1) + iters * population`` forecasts of at most
``lookahead`` s (captures end them early; each step computes each member once for the whole batch), then up
to ``certify`` forecasts to the horizon. Planar or not, as its members.
"""

from __future__ import annotations

import copy
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame import registry
from navgame.core import rng
from navgame.policies.adversaries import Adversary
from navgame.sim import CAPTURE, TIMEOUT, BatchSim

__all__ = ["Falsify", "ReplayPlans", "ParkedPlans"]

FloatArray = NDArray[np.float64]
_REST_STEPS = 20  # a forecast whose robot rests this many steps with every obstacle parked is stopped
_NEVER = math.inf
_STREAM = 7_100_000  # the search's random streams (navgame.core.rng), one per generation


class ParkedPlans:
    """Plays per-world, per-obstacle plans: obstacle ``j`` of world ``b`` follows member ``which[b, j]`` until
    ``until[b, j]`` s, then stands still. The members are built once and reset with the simulator."""

    def __init__(self, members: list[Adversary], which: NDArray[np.int64], until: FloatArray) -> None:
        self.members = members
        self.which = which
        self.until = until

    def reset(self, sim: BatchSim) -> None:
        for a in self.members:
            a.reset(sim)

    def parked(self, sim: BatchSim) -> NDArray[np.bool_]:
        """Per world (B,): every obstacle stands still from now on."""
        return np.all(sim.state.t[:, None] >= self.until - 1e-9, axis=1)

    def velocity(self, sim: BatchSim) -> FloatArray:
        """Obstacle velocities (B, m, n) this step; each member is computed once, if some obstacle follows it."""
        s = sim.state
        moving = (s.t[:, None] < self.until - 1e-9) & ~sim.done[:, None]
        out = np.zeros(s.obstacles.shape)
        for i, a in enumerate(self.members):
            sel = moving & (self.which == i)
            if sel.any():
                out = np.where(sel[..., None], np.asarray(a.act(sim), np.float64), out)
        return out


@dataclass
class Falsify(Adversary):
    """Per start, the plan (each obstacle: a strategy for a while, then parked) that an evolution strategy on
    exact forecasts finds to block the robot, certified by a forecast to the horizon (module docstring)."""

    members: str = "intercept+cage+cupguard+widecup+hugguard+shieldcup"
    times: str = "1+2+4+8"
    iters: int = 2
    population: int = 16
    elite: int = 8
    lookahead: float = 30.0
    wd: float = 1.0
    certify: int = 3
    store: str = ""
    name = "falsify"

    def __post_init__(self) -> None:
        checks = (
            (_whole(self.iters) and self.iters >= 0, "iters must be an integer >= 0"),
            (_whole(self.population) and self.population >= 2, "population must be an integer >= 2"),
            (_whole(self.elite) and self.elite >= 1, "elite must be an integer >= 1"),
            (_pos(self.lookahead), "lookahead must be a finite number of seconds > 0"),
            (_pos(self.wd) or self.wd == 0, "wd must be a finite number >= 0"),
            (_whole(self.certify) and self.certify >= 1, "certify must be an integer >= 1"),
        )
        for ok, msg in checks:
            if not ok:
                raise ValueError(f"{self.name}: {msg}")
        for key in ("iters", "population", "elite", "certify"):
            setattr(self, key, int(getattr(self, key)))
        try:
            self._times = [float(x) for x in str(self.times).split("+") if x]
        except ValueError:
            self._times = []
        if not self._times or not all(_pos(t) for t in self._times):
            raise ValueError(f"{self.name}: times must be '+'-separated seconds > 0, got {self.times!r}")
        self._specs = [m for m in str(self.members).split("+") if m]
        if not self._specs:
            raise ValueError(f"{self.name}: members must name at least one strategy, got {self.members!r}")
        self._members = _build(self.name, self._specs)
        self.records: list[dict[str, Any]] = []
        """The certified blocks found so far: ``seed``, ``v_robot_max``, ``v_obstacle_max``, ``controller``,
        ``members`` (each obstacle's strategy), ``until`` (its park time, s; null: never), ``outcome`` and
        ``steps`` of the forecast to the horizon."""
        self._play: ParkedPlans | None = None
        self._fresh = np.zeros(0, bool)
        self._certified = np.zeros(0, bool)

    def reset(self, sim: BatchSim) -> None:
        """Every world plans afresh at its first step."""
        B, m = sim.batch_size, sim.params.m
        self._play = ParkedPlans(self._members, np.zeros((B, m), np.int64), np.zeros((B, m)))
        self._play.reset(sim)
        self._fresh = np.zeros(B, bool)
        self._certified = np.zeros(B, bool)

    @property
    def certified(self) -> NDArray[np.bool_]:
        """Per world (B,): does it play a certified block (a plan forecast not to be captured)?"""
        return self._certified

    @property
    def plans(self) -> tuple[NDArray[np.int64], FloatArray]:
        """Per world and obstacle (B, m): the index into :attr:`specs` of the strategy it follows, and the
        time (s) it parks at (inf: never)."""
        if self._play is None:
            raise ValueError(f"{self.name}: call reset(sim) first")
        return self._play.which, self._play.until

    @property
    def specs(self) -> list[str]:
        """The members' specs."""
        return list(self._specs)

    def act(self, sim: BatchSim) -> FloatArray:
        s = sim.state
        if self._play is None or self._play.which.shape[0] != sim.batch_size:
            raise ValueError(
                f"{self.name}: call reset(sim) before act (the batch has {sim.batch_size} worlds)"
            )
        need = ~sim.done & (s.steps == 0) & ~self._fresh
        self._fresh = s.steps == 0  # a second call at the first step plays the plan made at the first
        if need.any():
            self._plan(sim, np.flatnonzero(need))
        return self._play.velocity(sim)

    # ----------------------------------------------------------------- search
    def _plan(self, sim: BatchSim, worlds: NDArray[np.int64]) -> None:
        W, m = worlds.size, sim.params.m
        M, G = len(self._members), len(self._times)
        grid = np.array(self._times + [_NEVER])
        which = np.repeat(np.repeat(np.arange(M), G + 1)[None, :, None], W, axis=0)
        which = np.broadcast_to(which, (W, M * (G + 1), m)).copy()
        until = np.broadcast_to(np.tile(grid, M)[None, :, None], which.shape).copy()
        score = self._evaluate(sim, worlds, which, until)
        seeds = sim.state.seeds[worlds]
        E, K = min(self.elite, which.shape[1]), self.population
        for it in range(self.iters):
            order = np.argsort(-score, axis=1, kind="stable")[:, :E]
            ew = np.take_along_axis(which, order[..., None], axis=1)
            eu = np.take_along_axis(until, order[..., None], axis=1)
            es = np.take_along_axis(score, order, axis=1)
            u = rng.uniform(seeds, _STREAM + it, (5, K, m))
            z = rng.normal(seeds, _STREAM + 100 + it, (K, m))
            parent = np.minimum((u[:, 0, :, 0] * E).astype(np.int64), E - 1)
            other = np.minimum((u[:, 1, :, 0] * E).astype(np.int64), E - 1)
            kw = np.take_along_axis(ew, parent[..., None], axis=1)
            ku = np.take_along_axis(eu, parent[..., None], axis=1)
            ow = np.take_along_axis(ew, other[..., None], axis=1)
            ou = np.take_along_axis(eu, other[..., None], axis=1)
            cross = u[:, 2] < 0.3  # an obstacle takes the other elite's strategy and park time
            kw, ku = np.where(cross, ow, kw), np.where(cross, ou, ku)
            finite = np.isfinite(ku)
            base = np.where(finite, ku, self.lookahead)
            mutated = np.clip(base * np.exp(0.6 * z), 0.2, self.lookahead)
            flip = u[:, 3] < 0.5  # its park time scaled (a never-parking obstacle gets one)
            ku = np.where(flip, mutated, ku)
            lone = (u[:, 4] < 0.1) & ~flip  # or never parked
            ku = np.where(lone, _NEVER, ku)
            ks = self._evaluate(sim, worlds, kw, ku)
            which = np.concatenate([ew, kw], axis=1)
            until = np.concatenate([eu, ku], axis=1)
            score = np.concatenate([es, ks], axis=1)
        self._certify_and_set(sim, worlds, which, until, score)

    def _members_copy(self) -> list[Adversary]:
        return copy.deepcopy(self._members)

    def _evaluate(
        self, sim: BatchSim, worlds: NDArray[np.int64], which: NDArray[np.int64], until: FloatArray
    ) -> FloatArray:
        """Scores (W, K) of the plans (W, K, m) by one batched forecast of W x K worlds from their start."""
        W, K, m = which.shape
        p = sim.params
        ctrl = copy.deepcopy(sim.controller)
        f = sim.replicate(np.repeat(worlds, K), ctrl)
        ctrl.reset(f)
        play = ParkedPlans(self._members_copy(), which.reshape(W * K, m), until.reshape(W * K, m))
        play.reset(f)
        fs = f.state
        window = min(float(self.lookahead), p.horizon * p.dt)
        rest = np.zeros(W * K, np.int64)
        tiny = 1e-3 * f.v_robot_max
        for _ in range(max(1, int(round(window / p.dt)))):
            if f.done.all():
                break
            f.step(play.velocity(f))
            still = play.parked(f) & (np.linalg.norm(fs.robot_velocity, axis=-1) < tiny)
            rest = np.where(still, rest + 1, 0)
            fs.outcome[(rest >= _REST_STEPS) & ~f.done] = TIMEOUT  # settled: stop forecasting it
        captured = (fs.outcome == CAPTURE) | np.isfinite(fs.capture_time)
        gap = np.maximum(np.linalg.norm(fs.robot - fs.target, axis=-1) - p.target_radius, 0.0) / p.rho0
        score = np.where(captured, np.nan_to_num(fs.capture_time, nan=0.0), window + self.wd * gap)
        return score.reshape(W, K)

    def _certify_and_set(
        self,
        sim: BatchSim,
        worlds: NDArray[np.int64],
        which: NDArray[np.int64],
        until: FloatArray,
        score: FloatArray,
    ) -> None:
        """Forecast each world's best plans to the horizon on a copy of the game, best first; the first that
        is not captured is a certified block and is played (else the best plan is)."""
        assert self._play is not None
        p = sim.params
        W = worlds.size
        rows = np.arange(W)
        order = np.argsort(-score, axis=1, kind="stable")
        window = min(float(self.lookahead), p.horizon * p.dt)
        chosen_w, chosen_u = which[rows, order[:, 0]], until[rows, order[:, 0]]
        certified = np.zeros(W, bool)
        for r in range(min(self.certify, order.shape[1])):
            live = ~certified & (score[rows, order[:, r]] >= window)  # not captured within the window
            if not live.any():
                break
            cw, cu = which[rows, order[:, r]], until[rows, order[:, r]]
            f_sim = copy.deepcopy(sim)
            mask = np.zeros(sim.batch_size, bool)
            mask[worlds[live]] = True
            f_sim.state.outcome[~mask] = TIMEOUT  # frozen: only the worlds being certified run
            f_play = ParkedPlans(self._members_copy(), self._play.which.copy(), self._play.until.copy())
            f_play.which[worlds], f_play.until[worlds] = cw, cu
            f_play.reset(f_sim)
            for _ in range(p.horizon):
                if f_sim.done.all():
                    break
                f_sim.step(f_play.velocity(f_sim))
            fs = f_sim.state
            ok = live & (fs.outcome[worlds] != CAPTURE) & ~np.isfinite(fs.capture_time[worlds])
            for i in np.flatnonzero(ok):
                b = int(worlds[i])
                self._record(sim, b, cw[i], cu[i], int(fs.outcome[b]), int(fs.steps[b]))
            take = ok[:, None]
            chosen_w, chosen_u = np.where(take, cw, chosen_w), np.where(take, cu, chosen_u)
            certified |= ok
        self._play.which[worlds], self._play.until[worlds] = chosen_w, chosen_u
        self._certified[worlds] = certified

    def _record(
        self, sim: BatchSim, b: int, which: NDArray[np.int64], until: FloatArray, outcome: int, steps: int
    ) -> None:
        ctrl = sim.controller
        rec = {
            "seed": int(sim.state.seeds[b]),
            "v_robot_max": float(sim.v_robot_max[b]),
            "v_obstacle_max": float(sim.v_obstacle_max[b]),
            "controller": spec() if callable(spec := getattr(ctrl, "spec", None)) else ctrl.name,
            "members": [self._specs[int(i)] for i in which],
            "until": [None if not math.isfinite(t) else float(t) for t in until],
            "outcome": outcome,
            "steps": steps,
        }
        self.records.append(rec)
        if self.store:
            path = Path(self.store)
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                with path.open("a") as fh:
                    fh.write(json.dumps(rec) + "\n")
                    fh.flush()
                    os.fsync(fh.fileno())
            except OSError as exc:
                raise OSError(
                    f"{self.name}: cannot append a certified block to {path} ({exc.strerror or exc}); pass a "
                    "writable store=PATH"
                ) from None

    def spec(self) -> str:
        out = (
            f"{self.name}:members={self.members},times={self.times},iters={self.iters},"
            f"population={self.population},elite={self.elite},lookahead={self.lookahead:g},wd={self.wd:g},"
            f"certify={self.certify}"
        )
        return out + (f",store={self.store}" if self.store else "")


@dataclass
class ReplayPlans(Adversary):
    """Plays the certified blocks that ``falsify:store=PATH`` stored (a JSON-lines file): in every world,
    the plan recorded for its seed and speed caps. A world without one is an error naming the file."""

    file: str = ""
    name = "replay"

    def __post_init__(self) -> None:
        if not self.file:
            raise ValueError(
                f"{self.name}: name the file of stored blocks, e.g. replay:file=runs/blocks.jsonl"
            )
        path = Path(self.file)
        try:
            lines = path.read_text().splitlines()
        except OSError as exc:
            raise ValueError(f"{self.name}: cannot read {path} ({exc.strerror or exc})") from None
        self._by_key: dict[tuple[int, float, float], tuple[list[str], list[float]]] = {}
        specs: list[str] = []
        for i, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                r = json.loads(line)
                key = (int(r["seed"]), float(r["v_robot_max"]), float(r["v_obstacle_max"]))
                members = [str(x) for x in r["members"]]
                until = [_NEVER if t is None else float(t) for t in r["until"]]
                if len(members) != len(until):
                    raise ValueError("members and until differ in length")
            except (ValueError, KeyError, TypeError) as exc:
                raise ValueError(
                    f"{self.name}: {path} line {i} is not a stored block ({exc}); write blocks with "
                    "falsify:store=PATH"
                ) from None
            self._by_key[key] = (members, until)
            specs += [x for x in members if x not in specs]
        self._specs = specs
        self._members = _build(self.name, specs)
        self._play: ParkedPlans | None = None

    def reset(self, sim: BatchSim) -> None:
        s = sim.state
        B, m = sim.batch_size, sim.params.m
        which = np.zeros((B, m), np.int64)
        until = np.zeros((B, m))
        for b in range(B):  # once per episode, at reset: a table look-up per world
            key = (int(s.seeds[b]), float(sim.v_robot_max[b]), float(sim.v_obstacle_max[b]))
            if key not in self._by_key:
                raise ValueError(
                    f"{self.name}: {self.file} holds no block for seed {key[0]} at v_robot_max {key[1]:g}, "
                    f"v_obstacle_max {key[2]:g}; replay a seed and speed ratio that it lists"
                )
            members, times = self._by_key[key]
            if len(members) != m:
                raise ValueError(f"{self.name}: the block for seed {key[0]} has {len(members)} obstacles, the "
                                 f"scenario {m}")  # fmt: skip
            which[b] = [self._specs.index(x) for x in members]
            until[b] = times
        self._play = ParkedPlans(self._members, which, until)
        self._play.reset(sim)

    def act(self, sim: BatchSim) -> FloatArray:
        if self._play is None:
            raise ValueError(f"{self.name}: call reset(sim) before act")
        return self._play.velocity(sim)

    def spec(self) -> str:
        return f"{self.name}:file={self.file}"


def _build(name: str, specs: list[str]) -> list[Adversary]:
    out = []
    for s in specs:
        try:
            out.append(registry.build("adversary", s))
        except (ValueError, OSError, registry.RegistryError) as exc:
            raise ValueError(f"{name}: member {s!r}: {exc}") from None
    return out


def _whole(v: Any) -> bool:
    return (
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and float(v).is_integer()
    )


def _pos(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0


registry.register("adversary", "falsify", Falsify, source="navgame")
registry.register("adversary", "replay", ReplayPlans, source="navgame")
