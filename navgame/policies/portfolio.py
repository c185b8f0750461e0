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
member that the forecast runs is, bit for bit, the one that then plays (a residual adversary on a portfolio
plays its residual on top in the forecasts too: :attr:`Portfolio.play_as`). Members only act while some running
world plays them, so their cost is paid where they are used.

==================  ==================================================  ===========================================
parameter           default                                             meaning
==================  ==================================================  ===========================================
members             "cage+intercept+cupguard+widecup+guard+leadcup+     '+'-separated registered strategies, tried
                    hugguard+shieldcup+pocket+trap"                     in this order (names with their default
                                                                        options, or one option each:
                                                                        ``cage:gap_margin=0.02``)
replan              100                                                 re-plan worlds forecast to be captured
                                                                        every this many steps (0: plan once, at the
                                                                        episode's start)
lookahead           0                                                   forecast this many steps (0: to the
                                                                        episode's horizon); a world still running
                                                                        at the forecast's end is scored by its
                                                                        distance to the target and stays open: it
                                                                        is re-planned like a capture
==================  ==================================================  ===========================================

Cost: at each plan, members are forecast in order over the planned worlds' remaining episode, each only where
no earlier member blocks: about twice a member's episode where the first member blocks every start, up to
``1 + len(members)`` times where none does (less where captures end forecasts early); the costly members
(``trap``) go last. Needs a controller that :func:`copy.deepcopy` can copy (ORCA's RVO2 simulators cannot be
copied) and that gives the robot's velocity itself (not the RL robot of :class:`navgame.envs.vec.RobotVecEnv`,
whose velocity comes from the agent). Planar or not: as its members.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from navgame import registry
from navgame.policies.adversaries import Adversary, forecast_copy, set_rows
from navgame.sim import CAPTURE, TIMEOUT, BatchSim, reset_hook

__all__ = ["Portfolio", "PORTFOLIO_SNARE", "SNARE_MEMBERS"]

# switch is not a member: it plays cage or intercept per world, which come first and win its ties
_DEFAULT_MEMBERS = "cage+intercept+cupguard+widecup+wideguard+leadcup+hugguard+shieldcup+pocket+trap"


def _steps(name: str, key: str, value: Any, meaning: str) -> int:
    """``value`` as a whole number of steps >= 0, else a one-line ValueError naming ``key``."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    ok = ok and math.isfinite(float(value)) and float(value).is_integer() and float(value) >= 0
    if not ok:
        raise ValueError(f"{name}: {key} must be an integer >= 0 ({meaning}), got {value!r}")
    return int(value)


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
        self.replan = _steps(self.name, "replan", self.replan, "0: plan once")
        self.lookahead = _steps(self.name, "lookahead", self.lookahead, "steps; 0: the horizon")
        self._specs = specs
        self._members = self._build()
        self.play_as: Callable[[Adversary], Adversary] | None = None
        """How a member is played, if not alone: a residual adversary on the portfolio sets its own policy on
        top of the member here (:meth:`navgame.policies.learned.PolicyAdversary.on_base`), so the forecasts play
        what is then played."""
        self._blank(0)

    def _blank(self, B: int, mask: np.ndarray | None = None) -> None:
        """The worlds ``mask`` (None: a new batch of ``B``) not planned yet."""
        self._choice = set_rows(getattr(self, "_choice", None), np.full(B, -1, np.int64), mask)
        self._blocked = set_rows(getattr(self, "_blocked", None), np.zeros(B, bool), mask)
        self._planned_at = set_rows(getattr(self, "_planned_at", None), np.zeros(B, np.int64), mask)

    def _build(self) -> list[Adversary]:
        out = []
        for s in self._specs:
            try:
                out.append(registry.build("adversary", s))
            except (ValueError, OSError, registry.RegistryError) as exc:
                raise ValueError(f"{self.name}: member {s!r}: {exc}") from None
        return out

    def reset(self, sim: BatchSim, mask: np.ndarray | None = None) -> None:
        """Reset the members with the worlds ``mask``, which are planned afresh at their first step."""
        for a in self._members:
            reset_hook(a, sim, mask)
        self._blank(sim.batch_size, mask)

    @property
    def choice(self) -> np.ndarray:
        """Per world (B,), the index into the members of the strategy it plays (-1 before its first plan)."""
        return self._choice

    @property
    def blocked(self) -> np.ndarray:
        """Per world (B,), whether its last plan forecast a block (the robot not captured by the end of its
        episode; with a ``lookahead``, only a forecast that reached the episode's end counts)."""
        return self._blocked

    @property
    def specs(self) -> list[str]:
        """The members' specs, in the order they are tried."""
        return list(self._specs)

    def act(self, sim: BatchSim) -> np.ndarray:
        s = sim.state
        B = sim.batch_size
        if self._choice.shape != (B,):
            raise ValueError(
                f"{self.name}: call reset(sim) before act: it was reset for {self._choice.shape[0]} worlds, the "
                f"simulator has {B}"
            )
        running = ~sim.done & ~np.isfinite(s.capture_time)  # tracking mode: a capture cannot be undone
        need = running & ((s.steps == 0) | (self._choice < 0))
        if self.replan:
            need |= running & ~self._blocked & (s.steps - self._planned_at >= self.replan)
        if need.any():
            self._plan(sim, need)
        out = np.zeros(s.obstacles.shape)
        live = ~sim.done
        for j, a in enumerate(self._members):
            sel = live & (self._choice == j)
            if sel.any():  # a member plans only where it plays (the trap's search is costly)
                out[sel] = np.asarray(a.act_in(sim, sel), np.float64)[sel]
        return out

    def forecast(
        self, sim: BatchSim, member: int, worlds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Play member ``member`` on a copy of the game in the worlds ``worlds`` ((B,) bool) from their current
        state. Per world (B,): captured in the forecast; final (the forecast reached the episode's end: a
        capture, a collision or the horizon); and the score (capture time if captured, else the horizon plus
        the final distance to the target: larger is better for the obstacles). The game and the member are
        untouched."""
        B = sim.batch_size
        worlds = np.asarray(worlds)
        if worlds.dtype != bool or worlds.shape != (B,):
            raise ValueError(
                f"{self.name}: worlds must be a (B,) = ({B},) bool mask, got {worlds.dtype} {worlds.shape}"
            )
        if not (isinstance(member, numbers.Integral) and 0 <= member < len(self._members)):
            raise ValueError(
                f"{self.name}: member must be an index in [0, {len(self._members)}), got {member!r}"
            )
        f_sim, f_adv = forecast_copy(self.name, sim, (sim, self._members[member]))
        if self.play_as is not None:
            f_adv = self.play_as(f_adv)
        f_sim.state.outcome[~worlds] = TIMEOUT  # frozen: the kernel and the members skip finished worlds
        fs = f_sim.state
        limit = self.lookahead or sim.params.horizon
        for _ in range(limit):
            if np.all(f_sim.done | np.isfinite(fs.capture_time)):
                break
            f_sim.step(f_adv.act(f_sim))
        captured = (fs.outcome == CAPTURE) | np.isfinite(fs.capture_time)  # tracking mode runs on
        final = captured | f_sim.done
        dist = np.linalg.norm(fs.robot - fs.target, axis=-1)
        late = sim.params.horizon * sim.params.dt + 1.0
        return captured, final, np.where(captured, fs.capture_time, late + dist)

    def _plan(self, sim: BatchSim, need: np.ndarray) -> None:
        """Members in order, each forecast only in the worlds that no earlier member blocks (the costly
        strategies go last); per world the member with the best score, the current one on ties."""
        K, B = len(self._members), need.shape[0]
        score = np.full((K, B), -np.inf)
        blocks = np.zeros((K, B), bool)
        open_ = need.copy()
        for j in range(K):
            if not open_.any():
                break
            cap, final, sc = self.forecast(sim, j, open_)
            blocks[j] = open_ & final & ~cap
            score[j] = np.where(open_, sc, -np.inf)
            open_ &= ~blocks[j]
        cur = self._choice
        cols = np.arange(B)
        best = np.argmax(score, axis=0)  # ties: the first member
        keep = (cur >= 0) & (score[np.maximum(cur, 0), cols] >= score[best, cols])  # ties: the current one
        pick = np.where(keep, cur, best)
        self._choice = np.where(need, pick, cur)
        self._blocked = np.where(need, blocks[pick, cols], self._blocked)
        self._planned_at = np.where(need, sim.state.steps, self._planned_at)

    def spec(self) -> str:
        return f"{self.name}:members={self.members},replan={self.replan},lookahead={self.lookahead}"


_CHEAP = _DEFAULT_MEMBERS.removesuffix("+trap")


SNARE_MEMBERS = _CHEAP + "+cage:gap_margin=0.02+cage:ring_margin=0.02+trap+snare"
"""``portfolio_snare``'s members: the portfolio's with two wider cages before the trap and ``snare`` (the trap
for high ratios) after it. The cages (``gap_margin`` or ``ring_margin`` 0.02) were picked on training starts
(base seed 5: ``python studies/portfolio_variants.py --controller navfn:k=1000 --ratio 4``). Snare is tried
only in the worlds that no other member blocks, so it costs where the others fail: at ratios >= 4 against
small k (``python studies/portfolio_choices.py`` prints the members' choices and costs)."""

PORTFOLIO_SNARE = registry.Preset(
    "portfolio_snare",
    Portfolio,
    {"members": SNARE_MEMBERS},
    "the portfolio with two wider cages, the trap and snare: the benchmark's strongest forecasting search",
)
"""``portfolio_snare``: :class:`Portfolio` with :data:`SNARE_MEMBERS` (a :class:`navgame.registry.Preset`)."""


registry.register("adversary", "portfolio", Portfolio, source="navgame")
registry.register("adversary", "portfolio_snare", PORTFOLIO_SNARE, source="navgame")
