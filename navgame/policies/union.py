"""The union of strategies: per world, the first member whose exact forecast blocks the robot, replayed.

``union`` plans once per episode, at its first step: it forecasts its members in order on copies of the game
(:func:`copy.deepcopy` of the simulator and of the member, as :class:`navgame.policies.portfolio.Portfolio`
does), each in the worlds that no earlier member blocks, and **records** every command the member gave. Each
world then replays the recorded commands of the first member that blocks it (else of the member whose forecast
delays the capture most), so its episode is, bit for bit, that forecast: a world is blocked by ``union`` if
and only if some member's forecast blocks it, and the first member's forecast is run on the whole batch, so in
those worlds the union plays exactly what that member plays alone. Replaying costs nothing: each member is
paid once, in the worlds that reach it.

``redteam`` is the union of the benchmark's strongest compositions: ``portfolio_snare`` (the portfolio of
feedback strategies with the trap and snare, :mod:`navgame.policies.portfolio`), then the falsification search
(``falsify``, :mod:`navgame.policies.falsify`: strategies held, then parked) where the portfolio does not
block. :attr:`Union.blocked_by` says, per world, which member's forecast blocked it.

==================  ================================  ===========================================================
parameter           default                           meaning
==================  ================================  ===========================================================
members             "portfolio_snare|falsify"         '|'-separated member specs, forecast in order (``|``
                    (``redteam``)                     because members may carry '+'; one option each, as a
                                                      spec's options are ','-separated)
==================  ================================  ===========================================================

Memory: the recorded commands, (B, horizon + 1, m, n) floats (4 MB for 50 worlds of swarm4 over 1,200 steps),
and as much again for the worlds a forecast plans: a benchmark's chunk, not a training VecEnv of thousands of
worlds. Needs a controller :func:`copy.deepcopy` can copy (not ORCA's RVO2 simulators: a one-line error). A
world first seen after its first step is planned from where it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navgame import registry
from navgame.policies.adversaries import Adversary, forecast_copy, set_rows
from navgame.sim import CAPTURE, TIMEOUT, BatchSim

__all__ = ["Union", "REDTEAM_MEMBERS"]

FloatArray = NDArray[np.float64]
REDTEAM_MEMBERS = "portfolio_snare|falsify"


@dataclass
class Union(Adversary):
    """Per world, the recorded forecast of the first member that blocks the robot (module docstring)."""

    members: str = REDTEAM_MEMBERS
    name = "union"

    def __post_init__(self) -> None:
        self._specs = [s.strip() for s in str(self.members).split("|") if s.strip()]
        if not self._specs:
            raise ValueError(f"{self.name}: members must name at least one adversary, got {self.members!r}")
        self._members: list[Adversary] = []
        for s in self._specs:
            try:
                self._members.append(registry.build("adversary", s))
            except (ValueError, OSError, registry.RegistryError) as exc:
                raise ValueError(f"{self.name}: member {s!r}: {exc}") from None
        self._record: NDArray[np.float64] = np.zeros((0, 0, 0, 0))
        self._blocked_by: NDArray[np.int64] = np.zeros(0, np.int64)
        self._choice: NDArray[np.int64] = np.zeros(0, np.int64)
        self._fresh: NDArray[np.bool_] = np.zeros(0, bool)

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        """The worlds ``mask`` are planned afresh at their first step."""
        p = sim.params
        B = sim.batch_size
        self._record = set_rows(self._record, np.zeros((B, p.horizon + 1, p.m, p.n)), mask)
        self._blocked_by = set_rows(self._blocked_by, np.full(B, -1, np.int64), mask)
        self._choice = set_rows(self._choice, np.full(B, -1, np.int64), mask)
        self._fresh = set_rows(self._fresh, np.zeros(B, bool), mask)

    @property
    def specs(self) -> list[str]:
        """The members' specs, in the order they are forecast."""
        return list(self._specs)

    @property
    def blocked_by(self) -> NDArray[np.int64]:
        """Per world (B,): the index of the first member whose forecast blocks the robot (-1: none does)."""
        return self._blocked_by

    @property
    def choice(self) -> NDArray[np.int64]:
        """Per world (B,): the member whose forecast it replays (-1 before its first step)."""
        return self._choice

    def act(self, sim: BatchSim) -> FloatArray:
        s = sim.state
        if self._choice.shape != (sim.batch_size,):
            raise ValueError(
                f"{self.name}: call reset(sim) before act (the batch has {sim.batch_size} worlds)"
            )
        # a world plans at its first step (once: a second call at that step replays the plan made at the
        # first), or when it is first seen later (from where it is)
        need = ~sim.done & (((s.steps == 0) & ~self._fresh) | (self._choice < 0))
        self._fresh = s.steps == 0
        if need.any():
            self._plan(sim, need)
        step = np.minimum(s.steps, self._record.shape[1] - 1)
        return self._record[np.arange(sim.batch_size), step]

    def _forecast(
        self, sim: BatchSim, j: int, worlds: NDArray[np.bool_]
    ) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
        """Member ``j`` on a copy of the game in ``worlds`` (B,) from their current state. Per world (B,):
        blocked (the forecast ended without a capture) and the score (the capture time, or the horizon plus
        the final distance to the target: larger is better for the obstacles); and the commands it gave in the
        planned worlds, (planned worlds, horizon + 1, m, n) by step, in the order of ``worlds``' rows."""
        f_sim, f_adv = forecast_copy(self.name, sim, (sim, self._members[j]))
        f_adv.reset(f_sim)
        fs = f_sim.state
        fs.outcome[~worlds] = TIMEOUT  # frozen: the kernel and the members skip finished worlds
        rows = np.flatnonzero(worlds)
        rec = np.zeros((rows.size,) + self._record.shape[1:])  # the planned worlds' commands, by step
        at = np.arange(rows.size)
        for _ in range(sim.params.horizon):
            if f_sim.done.all():
                break
            v = np.asarray(f_adv.act(f_sim), np.float64)
            live = ~f_sim.done[rows]
            rec[at[live], fs.steps[rows[live]]] = v[rows[live]]
            f_sim.step(v)
        p = sim.params
        captured = (fs.outcome == CAPTURE) | np.isfinite(fs.capture_time)
        dist = np.linalg.norm(fs.robot - fs.target, axis=-1)
        score = np.where(captured, np.nan_to_num(fs.capture_time), p.horizon * p.dt + 1.0 + dist)
        return worlds & f_sim.done & ~captured, score, rec

    def _plan(self, sim: BatchSim, need: NDArray[np.bool_]) -> None:
        """Members in order, each forecast in the worlds no earlier one blocks; per world the first that
        blocks, else the best score (ties: the earlier member)."""
        open_ = need.copy()
        best = np.full(sim.batch_size, -np.inf)
        self._blocked_by = np.where(need, -1, self._blocked_by)
        for j in range(len(self._members)):
            if not open_.any():
                break
            blocked, score, rec = self._forecast(sim, j, open_)
            better = open_ & (score > best)
            best = np.where(better, score, best)
            self._record[better] = rec[better[open_]]
            self._choice = np.where(better, j, self._choice)
            self._blocked_by = np.where(blocked, j, self._blocked_by)
            open_ &= ~blocked

    def spec(self) -> str:
        return f"{self.name}:members={self.members}"


def redteam(members: str = REDTEAM_MEMBERS) -> Union:
    """The benchmark's strongest red team: :class:`Union` of ``portfolio_snare`` and ``falsify``."""
    return Union(members=members)


registry.register("adversary", "union", Union, source="navgame")
registry.register("adversary", "redteam", redteam, source="navgame")
