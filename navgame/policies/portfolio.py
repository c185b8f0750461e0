"""The portfolio: per world, the strategy of a portfolio that the robot's own simulation says blocks it.

A white-box meta-strategy of the red team (Isaacs' "mixtures of roles" made exact): the robot's controller is
known and deterministic, so an adversary that can copy the simulator can *try* each of its strategies on a
copy of the game and play, in every world, the one that blocks the robot (or delays its capture most). Its
capture rate is therefore at most the per-start minimum over its members, well below the best member's rate
wherever different starts are blocked by different strategies. Switching adds to that: a world whose forecast
still ends in capture is re-planned every ``replan`` steps from its current state, so a strategy may take over
from another half-way (a herding phase, then a cage).

The forecast is exact when the members and the controller are deterministic and batch-independent (every
navgame strategy and controller is): the copy is the whole batch (:func:`copy.deepcopy` of the simulator,
controller included, and of the member), the worlds not being planned are marked finished in it, and the
member that the forecast runs is, bit for bit, the one that then plays. Members only act while some running
world plays them, so their cost is paid where they are used.

==================  ==================================================  ===========================================
parameter           default                                             meaning
==================  ==================================================  ===========================================
members             "cage+intercept+switch+cupguard+widecup+guard+      '+'-separated registered strategies (names
                    leadcup+hugguard+shieldcup+pocket"                  with their default options)
replan              100                                                 re-plan worlds forecast to be captured
                                                                        every this many steps (0: plan once, at the
                                                                        episode's start)
lookahead           0                                                   forecast this many steps (0: to the
                                                                        episode's horizon); a running world at the
                                                                        forecast's end counts as blocked, scored by
                                                                        its distance to the target
==================  ==================================================  ===========================================

Cost: at each plan, one forecast per member over the planned worlds' remaining episode, so roughly ``1 + len(
members)`` times a member's episode where every start is blocked by the first member tried, less where captures
end forecasts early. Needs a controller that :func:`copy.deepcopy` can copy (every navgame controller; ORCA's
RVO2 simulators cannot be copied). Planar or not: as its members.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from navgame import registry
from navgame.policies.adversaries import Adversary
from navgame.sim import CAPTURE, TIMEOUT, BatchSim

__all__ = ["Portfolio"]

_DEFAULT_MEMBERS = "cage+intercept+switch+cupguard+widecup+guard+leadcup+hugguard+shieldcup+pocket+trap"


@dataclass
class Portfolio(Adversary):
    """Per world, the member strategy that blocks the robot on an exact copy of the game (white box).

    See the module docstring for the rule, its parameters and its cost."""

    members: str = _DEFAULT_MEMBERS
    replan: int = 100
    lookahead: int = 0
    name = "portfolio"

    def __post_init__(self) -> None:
        specs = [s for s in str(self.members).split("+") if s]
        if not specs:
            raise ValueError(f"{self.name}: members must name at least one strategy, got {self.members!r}")
        if self.name in specs:
            raise ValueError(f"{self.name}: a portfolio cannot contain itself")
        if not (int(self.replan) == self.replan >= 0):
            raise ValueError(f"{self.name}: replan must be an integer >= 0 (0: plan once), got {self.replan}")
        if not (int(self.lookahead) == self.lookahead >= 0):
            raise ValueError(
                f"{self.name}: lookahead must be an integer >= 0 steps (0: the horizon), got {self.lookahead}"
            )
        self._specs = specs
        self._members = self._build()
        self.play_as: Callable[[Adversary], Adversary] | None = None
        """How a member is played, if not alone: a residual adversary on the portfolio sets its own policy on
        top of the member here (:meth:`navgame.policies.learned.PolicyAdversary.on_base`), so the forecasts play
        what is then played."""
        self._choice = np.empty(0, np.int64)
        self._blocked = np.empty(0, bool)
        self._planned_at = np.empty(0, np.int64)

    def _build(self) -> list[Adversary]:
        out = []
        for s in self._specs:
            try:
                out.append(registry.build("adversary", s))
            except (ValueError, registry.RegistryError) as exc:
                raise ValueError(f"{self.name}: member {s!r}: {exc}") from None
        return out

    def reset(self, sim: BatchSim) -> None:
        """Reset the members; every world is planned afresh at its first step. Per-world state is batch-first
        arrays, so a VecEnv's per-world reset (:func:`navgame.envs.vec.reset_rows`) keeps the running worlds'."""
        for a in self._members:
            a.reset(sim)
        B = sim.batch_size
        self._choice = np.full(B, -1, np.int64)
        self._blocked = np.zeros(B, bool)
        self._planned_at = np.zeros(B, np.int64)

    @property
    def choice(self) -> np.ndarray:
        """Per world (B,), the index into the members of the strategy it plays (-1 before its first plan)."""
        return self._choice

    @property
    def blocked(self) -> np.ndarray:
        """Per world (B,), whether its last plan forecast a block (the robot not captured by the horizon)."""
        return self._blocked

    @property
    def specs(self) -> list[str]:
        """The members' specs, in the order they are tried."""
        return list(self._specs)

    def act(self, sim: BatchSim) -> np.ndarray:
        s = sim.state
        B = sim.batch_size
        if self._choice.shape != (B,):
            self._choice = np.full(B, -1, np.int64)
            self._blocked = np.zeros(B, bool)
            self._planned_at = np.zeros(B, np.int64)
        running = ~sim.done
        need = running & ((s.steps == 0) | (self._choice < 0))
        if self.replan:
            need |= running & ~self._blocked & (s.steps - self._planned_at >= int(self.replan))
        if need.any():
            self._plan(sim, need)
        out = np.zeros(s.obstacles.shape)
        for j, a in enumerate(self._members):
            sel = running & (self._choice == j)
            if sel.any():
                out[sel] = np.asarray(a.act(sim), np.float64)[sel]
        return out

    def forecast(self, sim: BatchSim, member: int, worlds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Play member ``member`` on a copy of the game in the worlds ``worlds`` (B,) bool from their current
        state: per world (B,), captured in the forecast, and its score (capture time if captured, else the
        horizon plus the final distance to the target: larger is better for the obstacles). The game and the
        member are untouched."""
        f_sim, f_adv = copy.deepcopy((sim, self._members[member]))
        if self.play_as is not None:
            f_adv = self.play_as(f_adv)
        f_sim.state.outcome[~worlds] = TIMEOUT  # frozen: the kernel and the members skip finished worlds
        limit = int(self.lookahead) or sim.params.horizon
        for _ in range(limit):
            if f_sim.done.all():
                break
            f_sim.step(f_adv.act(f_sim))
        fs = f_sim.state
        captured = (fs.outcome == CAPTURE) | np.isfinite(fs.capture_time)  # tracking mode runs on
        dist = np.linalg.norm(fs.robot - fs.target, axis=-1)
        late = sim.params.horizon * sim.params.dt + 1.0
        return captured, np.where(captured, fs.capture_time, late + dist)

    def _plan(self, sim: BatchSim, need: np.ndarray) -> None:
        """Members in order, each forecast only in the worlds that no earlier member blocks (the costly
        strategies go last); per world the member with the best score, the current one on ties."""
        K, B = len(self._members), need.shape[0]
        score = np.full((K, B), -np.inf)
        captured = np.ones((K, B), bool)
        open_ = need.copy()
        for j in range(K):
            if not open_.any():
                break
            cap, sc = self.forecast(sim, j, open_)
            captured[j] = np.where(open_, cap, True)
            score[j] = np.where(open_, sc, -np.inf)
            open_ &= cap
        cur = self._choice
        cols = np.arange(B)
        best = np.argmax(score, axis=0)  # ties: the first member
        keep = (cur >= 0) & (score[np.maximum(cur, 0), cols] >= score[best, cols])  # ties: the current one
        pick = np.where(keep, cur, best)
        self._choice = np.where(need, pick, cur)
        self._blocked = np.where(need, ~captured[pick, cols], self._blocked)
        self._planned_at = np.where(need, sim.state.steps, self._planned_at)

    def spec(self) -> str:
        return f"{self.name}:members={self.members},replan={self.replan},lookahead={self.lookahead}"


registry.register("adversary", "portfolio", Portfolio, source="navgame")
