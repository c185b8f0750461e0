"""Falsification search: per start, an open-loop plan of the obstacles that blocks the robot, certified.

The method of falsification tools for cyber-physical systems (S-TaLiRo, Breach, VerifAI): treat the closed
loop as a black box, search the adversary's *plan* per start for a counterexample (here: the robot not
captured), and report only counterexamples that an exact forecast of the game confirms. It complements the
portfolio (:mod:`navgame.policies.portfolio`), whose feedback strategies hold fine dynamic formations: the
plans here find **static traps**, where the obstacles move for a while and then stand still where they make a
spurious minimum of phi on the robot's path.

**Plans.** Obstacle ``j`` runs at its world's full speed on a constant heading for ``stop_j`` s (at most
``plan_time``), then stands still for good: ``n + 1`` numbers per obstacle, generic (no navgame strategy
among the seeds).

**Search**, per world: ``samples`` random plans (uniform headings, stop times uniform in ``[0, plan_time]``),
then ``iters`` generations of an evolution strategy with elitism (the ``elite`` best so far; ``population``
mutations of them: headings turned by a normal angle, stop times scaled by a log-normal factor, an
obstacle's plan swapped with another elite's), scored by the look-ahead model of
:mod:`navgame.policies.lookahead` (numba: the robot's saturated navfn law at its ``k``, about 0.1-0.3 ms a
plan): the capture time, or ``plan_time + settle`` plus ``wd`` times the final distance to the target
surface if the model's robot is not captured by then (it runs on ``settle`` s after the last obstacle
stopped, so only traps that hold score as blocks). An evolution strategy rather than a single-Gaussian
cross-entropy method because the landscape is multimodal (several formations trap the same start, and the
mean of two traps is none).

**Certification.** The model is approximate, so the best ``certify`` plans that it scores as blocks are
forecast in turn from the start to the episode's horizon on an exact copy of the game (:func:`copy.deepcopy`
of the simulator, as the portfolio does): a plan is a **certified block** when that forecast does not end in a
capture, and it is then what the world plays, so the episode is, bit for bit, the forecast. A world without
one stands still. :attr:`Falsify.records` lists the certified blocks (seed, speed caps, controller, plan) and
``store=PATH`` appends them to a JSON-lines file that ``replay:file=PATH`` plays back against the same robot
(``navgame render swarm4 --seed SEED --speed-ratio R --k K --adversary replay:file=PATH`` for navfn at k K).

Planning happens once per episode, at its first step (a VecEnv's per-world reset re-plans that world; a world
first seen later plans from where it is, and its block is certified but not stored: a stored plan replays from
the start). Deterministic: the search's random numbers are keyed by the world's seed (:mod:`navgame.core.rng`).

==================  =======  ==================================================================================
parameter           default  meaning
==================  =======  ==================================================================================
samples             6000     random plans per world (>= 1)
iters               3        evolution-strategy generations (>= 0)
population          800      plans per generation (>= 1)
elite               16       plans kept (>= 1)
plan_time           20.0     the longest an obstacle moves before it parks (s)
settle              8.0      the model's robot runs on this long after the last obstacle stops (s)
k                   0        the robot's k in the model; 0: the simulator's navfn controller's (10 for others)
dt_look             0.05     the model's step (s)
wd                  1.0      weight of the final distance in a score (s per rho0)
certify             4        plans forecast exactly per world, best first (>= 1)
store               ""       append certified blocks to this JSON-lines file
==================  =======  ==================================================================================

Cost per planned world: ``samples + iters * population`` model plans (70-100 microseconds each here), then
up to ``certify`` exact forecasts to the horizon: about 0.65 CPU s per episode at the defaults against navfn
k = 10 at ratio 8 (``python benchmarks/redteam_cost.py --ratio 8``). Any controller that
:func:`copy.deepcopy` can copy (not ORCA's RVO2 simulators: a one-line error); the model is a proposal, only
the exact forecast decides. Planar or not.
"""

from __future__ import annotations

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
from navgame.policies.adversaries import Adversary, forecast_copy, set_rows
from navgame.policies.lookahead import model_k, score_plans
from navgame.sim import CAPTURE, TIMEOUT, BatchSim

__all__ = ["Falsify", "HeadingPlans", "ReplayPlans"]

FloatArray = NDArray[np.float64]
_STREAM = 7_100_000  # the search's random streams (navgame.core.rng), one per draw


class HeadingPlans:
    """Per world (B,) and obstacle (m,): a velocity ``vel`` (B, m, n), world units, held for ``stop`` (B, m)
    s from the episode's start, then standing still."""

    def __init__(self, vel: FloatArray, stop: FloatArray) -> None:
        self.vel = vel
        self.stop = stop

    def velocity(self, sim: BatchSim) -> FloatArray:
        """Obstacle velocities (B, m, n) this step (a partial last step where a stop falls inside it)."""
        frac = np.clip((self.stop - sim.state.t[:, None]) / sim.params.dt, 0.0, 1.0)
        return self.vel * frac[..., None]


@dataclass
class Falsify(Adversary):
    """Per start, a plan (constant headings, then parked) that an evolution strategy on the look-ahead model
    proposes and an exact forecast to the horizon certifies as a block (module docstring)."""

    samples: int = 6000
    iters: int = 3
    population: int = 800
    elite: int = 16
    plan_time: float = 20.0
    settle: float = 8.0
    k: float = 0.0
    dt_look: float = 0.05
    wd: float = 1.0
    certify: int = 4
    store: str = ""
    name = "falsify"

    def __post_init__(self) -> None:
        checks = (
            (_whole(self.samples) and self.samples >= 1, "samples must be an integer >= 1"),
            (_whole(self.iters) and self.iters >= 0, "iters must be an integer >= 0"),
            (_whole(self.population) and self.population >= 1, "population must be an integer >= 1"),
            (_whole(self.elite) and self.elite >= 1, "elite must be an integer >= 1"),
            (_pos(self.plan_time), "plan_time must be a finite number of seconds > 0"),
            (_pos(self.settle) or self.settle == 0, "settle must be a finite number of seconds >= 0"),
            (
                self.k == 0 or (_pos(self.k) and self.k >= 1),
                "k must be 0 (the robot's) or a finite number >= 1",
            ),
            (_pos(self.dt_look), "dt_look must be a finite number of seconds > 0"),
            (_pos(self.wd) or self.wd == 0, "wd must be a finite number >= 0"),
            (_whole(self.certify) and self.certify >= 1, "certify must be an integer >= 1"),
        )
        for ok, msg in (*checks, (isinstance(self.store, str), "store must be a path (a string)")):
            if not ok:
                raise ValueError(f"{self.name}: {msg}")
        for key in ("samples", "iters", "population", "elite", "certify"):
            setattr(self, key, int(getattr(self, key)))
        self.records: list[dict[str, Any]] = []
        """The certified blocks found so far: ``seed``, ``v_robot_max``, ``v_obstacle_max``, ``controller``,
        ``velocity`` (m x n, world units), ``stop`` (m, s), and ``outcome`` and ``steps`` of the forecast."""
        # per-world state, batch-first arrays (a VecEnv's per-world reset keeps the running worlds' rows):
        # the played plan (velocities, absolute stop times), planned since the world's start, certified
        self._vel: FloatArray = np.zeros((0, 0, 0))
        self._stop: FloatArray = np.zeros((0, 0))
        self._planned: NDArray[np.bool_] = np.zeros(0, bool)
        self._fresh: NDArray[np.bool_] = np.zeros(0, bool)
        self._certified: NDArray[np.bool_] = np.zeros(0, bool)

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        """The worlds ``mask`` plan afresh at their first step."""
        shape = sim.state.obstacles.shape
        self._vel = set_rows(self._vel, np.zeros(shape), mask)
        self._stop = set_rows(self._stop, np.zeros(shape[:2]), mask)
        self._planned = set_rows(self._planned, np.zeros(shape[0], bool), mask)
        self._fresh = set_rows(self._fresh, np.zeros(shape[0], bool), mask)
        self._certified = set_rows(self._certified, np.zeros(shape[0], bool), mask)

    @property
    def certified(self) -> NDArray[np.bool_]:
        """Per world (B,): does it play a certified block?"""
        return self._certified

    def act(self, sim: BatchSim) -> FloatArray:
        s = sim.state
        if self._vel.shape != s.obstacles.shape:
            raise ValueError(
                f"{self.name}: call reset(sim) before act (the batch has {sim.batch_size} worlds)"
            )
        # a world plans at its first step (once: a second call at that step plays the plan made at the
        # first), or when it is first seen later (it then plans from where it is)
        start = (s.steps == 0) & ~self._fresh
        need = ~sim.done & (start | ~self._planned)
        self._fresh = s.steps == 0
        if need.any():
            self._plan(sim, np.flatnonzero(need))
        return HeadingPlans(self._vel, self._stop).velocity(sim)

    # ----------------------------------------------------------------- search
    def _plan(self, sim: BatchSim, worlds: NDArray[np.int64]) -> None:
        forecast_copy(
            self.name, sim, sim.controller
        )  # fail at once, not only where a proposal needs certifying
        s, p = sim.state, sim.params
        m, n = p.m, p.n
        inv = 1.0 / p.rho0
        T = float(self.plan_time) + float(self.settle)
        k = model_k(sim, self.k)
        orad = np.asarray(p.obstacle_radii, np.float64) * inv
        seeds = s.seeds[worlds]
        K = self.population
        cand_h, cand_s, cand_sc = [], [], []
        for i, b in enumerate(worlds):  # one world at a time: its draws are its own streams (per seed)
            vo = float(sim.v_obstacle_max[b]) * inv
            one = seeds[i : i + 1]

            def score(h: FloatArray, st: FloatArray, b: int = int(b), vo: float = vo) -> FloatArray:
                return score_plans(
                    s.robot[b] * inv, s.obstacles[b] * inv, np.ascontiguousarray(h * vo), np.ascontiguousarray(st),
                    s.target[b] * inv, orad, p.target_radius * inv, k, float(sim.v_robot_max[b]) * inv, T,
                    float(self.dt_look), p.separation * inv, float(self.wd),
                )  # fmt: skip

            h = _unit(rng.normal(one, _STREAM, (self.samples, m, n))[0])
            st = self.plan_time * rng.uniform(one, _STREAM + 1, (self.samples, m))[0]
            sc = score(h, st)
            for it in range(self.iters):
                E = min(self.elite, sc.size)
                top = np.argsort(-sc, kind="stable")[:E]
                h, st, sc = h[top], st[top], sc[top]
                u = rng.uniform(one, _STREAM + 10 + 3 * it, (4, K, m))[0]
                z = rng.normal(one, _STREAM + 11 + 3 * it, (2, K, m, n))[0]
                parent = np.minimum((u[0, :, 0] * E).astype(np.int64), E - 1)
                other = np.minimum((u[1, :, 0] * E).astype(np.int64), E - 1)
                swap = u[2] < 0.25
                kh = np.where(swap[..., None], h[other], h[parent])
                ks = np.where(swap, st[other], st[parent])
                kh = _unit(kh + 0.3 * 0.5**it * z[0])
                ks = np.clip(ks * np.exp(0.4 * 0.5**it * z[1][..., 0]), 0.0, self.plan_time)
                ks = np.where(u[3] < 0.05, 0.0, ks)  # an obstacle may stay put
                h, st = np.concatenate([h, kh]), np.concatenate([st, ks])
                sc = np.concatenate([sc, score(kh, ks)])
            top = np.argsort(-sc, kind="stable")[: self.certify]
            cand_h.append(h[top] * vo * p.rho0)
            cand_s.append(st[top])
            cand_sc.append(sc[top])
        self._certify_and_set(sim, worlds, np.stack(cand_h, 1), np.stack(cand_s, 1), np.stack(cand_sc, 1), T)

    def _certify_and_set(
        self,
        sim: BatchSim,
        worlds: NDArray[np.int64],
        vel: FloatArray,
        stop: FloatArray,
        score: FloatArray,
        T: float,
    ) -> None:
        """Forecast each world's proposals (C, W, m, ...) to the horizon on a copy of the game, best first; the
        first that is not captured is a certified block and is played (else the world stands still)."""
        p = sim.params
        W = worlds.size
        t0 = sim.state.t[worlds][:, None]
        stop = stop + t0  # absolute times: a world planned after its start moves from now
        certified = np.zeros(W, bool)
        self._vel[worlds], self._stop[worlds] = 0.0, 0.0
        self._planned[worlds] = True
        for r in range(vel.shape[0]):
            live = ~certified & (score[r] >= T)  # the model's robot is not captured
            if not live.any():
                break
            f_sim = forecast_copy(self.name, sim, sim)
            mask = np.zeros(sim.batch_size, bool)
            mask[worlds[live]] = True
            f_sim.state.outcome[~mask] = TIMEOUT  # frozen: only the worlds being certified run
            f_play = HeadingPlans(self._vel.copy(), self._stop.copy())
            f_play.vel[worlds], f_play.stop[worlds] = vel[r], stop[r]
            for _ in range(p.horizon):
                if f_sim.done.all():
                    break
                f_sim.step(f_play.velocity(f_sim))
            fs = f_sim.state
            ok = live & (fs.outcome[worlds] != CAPTURE) & ~np.isfinite(fs.capture_time[worlds])
            for i in np.flatnonzero(ok):
                b = int(worlds[i])
                self._vel[b], self._stop[b] = vel[r, i], stop[r, i]
                if sim.state.steps[b] == 0:  # a plan from the start replays from the start
                    self._record(sim, b, int(fs.outcome[b]), int(fs.steps[b]))
            certified |= ok
        self._certified[worlds] = certified

    def _record(self, sim: BatchSim, b: int, outcome: int, steps: int) -> None:
        ctrl = sim.controller
        rec = {
            "seed": int(sim.state.seeds[b]),
            "v_robot_max": float(sim.v_robot_max[b]),
            "v_obstacle_max": float(sim.v_obstacle_max[b]),
            "controller": spec() if callable(spec := getattr(ctrl, "spec", None)) else ctrl.name,
            "velocity": self._vel[b].tolist(),
            "stop": self._stop[b].tolist(),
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

    def spec_values(self) -> str:
        """The options as ``key=value`` pairs."""
        return (
            f"samples={self.samples},iters={self.iters},population={self.population},elite={self.elite},"
            f"plan_time={self.plan_time!r},settle={self.settle!r},k={self.k!r},dt_look={self.dt_look!r},"
            f"wd={self.wd!r},certify={self.certify}" + (f",store={self.store}" if self.store else "")
        )

    def spec(self) -> str:
        return f"{self.name}:{self.spec_values()}"


@dataclass
class ReplayPlans(Adversary):
    """Plays the certified blocks that ``falsify:store=PATH`` stored (a JSON-lines file): in every world, the
    plan recorded for its seed, speed caps and robot (the controller's spec). A world without one is an error
    that names the file and what it holds for that seed."""

    file: str = ""
    name = "replay"

    def __post_init__(self) -> None:
        if not self.file or not isinstance(self.file, str):
            raise ValueError(
                f"{self.name}: name the file of stored blocks, e.g. replay:file=runs/blocks.jsonl"
            )
        path = Path(self.file)
        try:
            lines = path.read_text().splitlines()
        except OSError as exc:
            raise ValueError(f"{self.name}: cannot read {path} ({exc.strerror or exc})") from None
        self._by_key: dict[tuple[int, float, float, str], tuple[FloatArray, FloatArray]] = {}
        for i, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                r = json.loads(line)
                key = (
                    int(r["seed"]),
                    float(r["v_robot_max"]),
                    float(r["v_obstacle_max"]),
                    str(r["controller"]),
                )
                vel = np.asarray(r["velocity"], np.float64)
                stop = np.asarray(r["stop"], np.float64)
                if vel.ndim != 2 or stop.shape != vel.shape[:1]:
                    raise ValueError("velocity must be m x n and stop m long")
            except (ValueError, KeyError, TypeError) as exc:
                raise ValueError(
                    f"{self.name}: {path} line {i} is not a stored block ({exc}); write blocks with "
                    "falsify:store=PATH"
                ) from None
            self._by_key[key] = (vel, stop)
        self._vel: FloatArray = np.zeros((0, 0, 0))
        self._stop: FloatArray = np.zeros((0, 0))

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        """The worlds ``mask`` look up their stored blocks."""
        s = sim.state
        vel = np.zeros(s.obstacles.shape)
        stop = np.zeros(s.obstacles.shape[:2])
        ctrl = sim.controller
        robot = spec() if callable(spec := getattr(ctrl, "spec", None)) else ctrl.name
        rows = range(sim.batch_size) if mask is None else np.flatnonzero(mask).tolist()
        for b in rows:  # once per episode: a table look-up per world
            key = (int(s.seeds[b]), float(sim.v_robot_max[b]), float(sim.v_obstacle_max[b]), robot)
            if key not in self._by_key:
                held = sorted({(k[1] / k[2], k[3]) for k in self._by_key if k[0] == key[0]})
                what = "; it holds " + ", ".join(f"ratio {r!r} against {c}" for r, c in held) if held else ""
                raise ValueError(
                    f"{self.name}: {self.file} holds no block for seed {key[0]} at ratio {key[1] / key[2]!r} "
                    f"against {robot}{what}; replay a seed, ratio and robot that it lists"
                )
            v, st = self._by_key[key]
            if v.shape != vel.shape[1:]:
                raise ValueError(
                    f"{self.name}: the block for seed {key[0]} moves {v.shape} obstacles x dimensions, the "
                    f"scenario has {vel.shape[1:]}"
                )
            vel[b], stop[b] = v, st
        self._vel, self._stop = set_rows(self._vel, vel, mask), set_rows(self._stop, stop, mask)

    def act(self, sim: BatchSim) -> FloatArray:
        if self._vel.shape != sim.state.obstacles.shape:
            raise ValueError(f"{self.name}: call reset(sim) before act")
        return HeadingPlans(self._vel, self._stop).velocity(sim)

    def spec(self) -> str:
        return f"{self.name}:file={self.file}"


def _unit(v: FloatArray) -> FloatArray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _whole(v: Any) -> bool:
    return (
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and float(v).is_integer()
    )


def _pos(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0


registry.register("adversary", "falsify", Falsify, source="navgame")
registry.register("adversary", "replay", ReplayPlans, source="navgame")
