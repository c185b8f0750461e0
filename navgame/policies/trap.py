"""The trap: white-box model-predictive blocking against the navigation-function robot (receding horizon).

The look-ahead itself is :func:`navgame.policies.lookahead.lookahead_plan` (numba); this module holds the
strategy around it: the candidates, the held plan and its per-world state. :mod:`navgame.policies.redteam`
registers it as ``trap`` and its high-ratio preset as ``snare``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navgame import registry
from navgame.policies.adversaries import Adversary, set_rows
from navgame.policies.lookahead import lookahead_plan, model_k
from navgame.sim import reset_hook

__all__ = ["Trap"]


@dataclass
class Trap(Adversary):
    """White-box model-predictive blocking (receding horizon) against the navigation-function robot.

    Every ``replan`` steps (per world, on its step count) each world simulates the robot's known law — ``u =
    -v_r grad phi / |grad phi|`` at the robot's ``k``, on the world scaled to rho0 = 1 — ``horizon`` s ahead
    while the obstacles hold candidate constant velocities, and scores a candidate by the capture time if the
    robot captures within the horizon, else ``horizon + wd * (its final distance to the target surface)``.
    Candidates: the plan held since the last replan, the ``priors`` (registered strategies' current
    velocities, capped at full speed) and standing still; then ``sweeps`` rounds of coordinate ascent in which
    each obstacle in turn tries ``n_dirs`` headings at full speed and stopping. The best plan is played (and
    held) until the next replan. In effect the obstacles steer the robot into a spurious local minimum of phi
    that they create (at uncertified k) or a dynamic block, and then stand still or shadow it. Planar worlds;
    deterministic and batch-independent; the model ignores the robot's substeps and speed gain (saturated law).
    Cost: about ``(P (1 + arrive) + 1 + sweeps * m * (n_dirs * len(stops) + 1)) * (horizon + settle) /
    dt_look`` navfn evaluations per world and replan (~0.2-0.6 ms per world-step at the defaults, one core).
    The defaults of ``settle``, ``stops`` and ``arrive`` give the plans described above; the ``snare`` preset
    (:data:`navgame.policies.redteam.PRESETS`) turns them on.

    ==================  =================  ======================================================
    parameter           default            meaning
    ==================  =================  ======================================================
    k                   0                  the robot's k in the model; 0: the simulator's navfn
                                           controller's k (10 for any other controller)
    horizon             3.0                look-ahead (s)
    dt_look             0.05               look-ahead step (s), shortened near surfaces
    replan              4                  replan every this many steps (>= 1)
    n_dirs              8                  headings tried per obstacle (>= 1)
    sweeps              1                  rounds of coordinate ascent (>= 0)
    wd                  1.0                weight of the final distance in the score (s per rho0)
    priors              "intercept+cage"   '+'-separated registered strategies seeding the plan
    settle              0.0                after the horizon the obstacles stand still and the robot
                                           runs on for this long (s): plans whose block outlasts
                                           the obstacles' motion (a static trap) score higher
    stops               "1"                '+'-separated fractions of the horizon: each heading of
                                           the ascent is also tried moving for only that long, then
                                           standing still ("1": moving throughout, the old plans)
    arrive              False              each prior also as "full speed to its one-step target,
                                           then stop" (formations that park, e.g. a pocket)
    ==================  =================  ======================================================
    """

    k: float = 0.0
    horizon: float = 3.0
    dt_look: float = 0.05
    replan: int = 4
    n_dirs: int = 8
    sweeps: int = 1
    wd: float = 1.0
    priors: str = "intercept+cage"
    settle: float = 0.0
    stops: str = "1"
    arrive: bool = False
    name = "trap"

    def __post_init__(self) -> None:
        checks = (
            (
                self.k == 0 or 1 <= self.k < math.inf,
                f"k must be 0 (the robot's) or a finite number >= 1, got {self.k}",
            ),
            (0 < self.horizon < math.inf, f"horizon must be > 0 s, got {self.horizon}"),
            (0 < self.dt_look <= self.horizon, f"dt_look must be in (0, horizon], got {self.dt_look}"),
            (int(self.replan) == self.replan >= 1, f"replan must be an integer >= 1, got {self.replan}"),
            (int(self.n_dirs) == self.n_dirs >= 1, f"n_dirs must be an integer >= 1, got {self.n_dirs}"),
            (int(self.sweeps) == self.sweeps >= 0, f"sweeps must be an integer >= 0, got {self.sweeps}"),
            (self.wd >= 0, f"wd must be >= 0, got {self.wd}"),
            (0 <= self.settle < math.inf, f"settle must be >= 0 s, got {self.settle}"),
        )
        for ok, msg in checks:
            if not ok:
                raise ValueError(f"{self.name}: {msg}")
        try:
            self._durs = np.array([float(f) for f in str(self.stops).split("+") if f], np.float64)
        except ValueError:
            self._durs = np.empty(0)
        if not (self._durs.size and np.all((self._durs > 0) & (self._durs <= 1))):
            raise ValueError(
                f"{self.name}: stops must be '+'-separated fractions in (0, 1], got {self.stops!r}"
            )
        self._prior_advs = [registry.build("adversary", s) for s in str(self.priors).split("+") if s]
        self._plan: np.ndarray | None = None

    def robot_k(self, sim) -> float:
        """The k of the modelled robot."""
        return model_k(sim, self.k)

    def reset(self, sim, mask=None) -> None:
        """The worlds ``mask`` forget their plans (held plan, its stop times, its start, the step last
        planned: batch-first arrays); the priors reset with them."""
        self._blank(sim.state, mask)
        for a in self._prior_advs:
            reset_hook(a, sim, mask)

    def _blank(self, s, mask=None) -> None:
        """No plan yet in the worlds ``mask`` (None: all): standing still, "moving throughout", never planned."""
        B, m, n = s.obstacles.shape
        self._plan = set_rows(self._plan, np.zeros((B, m, n)), mask)
        self._stop = set_rows(getattr(self, "_stop", None), np.full((B, m), float(self.horizon)), mask)
        self._t0 = set_rows(getattr(self, "_t0", None), s.t.copy(), mask)
        self._last = set_rows(getattr(self, "_last", None), np.full(B, -1, np.int64), mask)

    def act(self, sim):
        return self.act_in(sim, np.ones(sim.batch_size, bool))

    def act_in(self, sim, worlds):
        """As :meth:`act`, planning only in ``worlds`` (the others keep their held plans)."""
        s, p = sim.state, sim.params
        B, m, n = s.obstacles.shape
        if n != 2:
            raise ValueError(f"{self.name}: planar worlds only (n = 2), got n = {n}")
        vo = sim.v_obstacle_max
        H = float(self.horizon)
        if self._plan is None or self._plan.shape != (B, m, n):
            self._blank(s)
        # a second call at the same step (a VecEnv's restart) plays the plan made at the first
        active = worlds & ~sim.done & (s.steps % int(self.replan) == 0) & (self._last != s.steps)
        if active.any():
            cand = [np.asarray(a.act(sim), np.float64) for a in self._prior_advs] + [np.zeros((B, m, n))]
            pri = np.stack(cand, axis=1)
            nrm = np.linalg.norm(pri, axis=-1, keepdims=True)
            cap = vo[:, None, None, None]
            pstop = np.full(pri.shape[:3], H)
            if self.arrive:  # each prior also as "go at full speed to its one-step target, then stop"
                arr = np.minimum(nrm[..., 0] * p.dt / np.maximum(cap[..., 0], 1e-300), H)
                pri = np.concatenate([pri, pri], axis=1)
                pstop = np.concatenate([pstop, arr], axis=1)
                nrm = np.concatenate([nrm, nrm], axis=1)
            pri = np.where(nrm > cap, pri * cap / np.maximum(nrm, 1e-300), pri)
            # the held plan's remaining motion: a full-horizon stop is "moving throughout"
            el = (s.t - self._t0)[:, None]
            held = np.where(self._stop >= H - 1e-9, H, np.maximum(self._stop - el, 0.0))
            stop = np.ascontiguousarray(np.where(active[:, None], held, self._stop))
            inv = 1.0 / p.rho0
            plan = np.ascontiguousarray(self._plan * inv)
            lookahead_plan(
                np.ascontiguousarray(s.robot * inv),
                np.ascontiguousarray(s.obstacles * inv),
                np.ascontiguousarray(s.target * inv),
                active,
                np.asarray(p.obstacle_radii, np.float64) * inv,
                p.target_radius * inv,
                self.robot_k(sim),
                sim.v_robot_max * inv,
                vo * inv,
                H + float(self.settle),
                float(self.dt_look),
                p.separation * inv,
                float(self.wd),
                np.ascontiguousarray(pri * inv),
                np.ascontiguousarray(pstop),
                plan,
                stop,
                int(self.n_dirs),
                self._durs * H,
                int(self.sweeps),
                np.empty(B),
            )
            self._plan = plan * p.rho0
            self._stop = stop
            self._t0 = np.where(active, s.t, self._t0)
            self._last = np.where(active, s.steps, self._last)
        # obstacle j moves for the first stop[j] s after its world's last replan (a partial last step)
        frac = np.clip((self._stop - (s.t - self._t0)[:, None]) / p.dt, 0.0, 1.0)
        frac = np.where(self._stop >= H - 1e-9, 1.0, frac)
        return self._plan * frac[..., None]
