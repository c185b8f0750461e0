"""The settings of a robot training run (:class:`RobotTrainConfig`, its fields the flags of ``navgame
train-robot`` and the keys of its TOML files) and how a bare adversary name reads in a scenario
(:func:`resolve_adversary`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from baselines.geometry import GeometryFeatures
from navgame.game import scenarios
from training.config import ConfigError, PPOConfig, split_specs

__all__ = ["RobotTrainConfig", "resolve_adversary"]


@dataclass
class RobotTrainConfig(PPOConfig):
    """Every setting of a robot training run (the fields of :class:`~training.config.PPOConfig` and these;
    logged to ``config.json``). Timesteps are robot-steps (one world for one step). A TOML file may nest its
    keys in a ``[train_robot]`` table."""

    TOML_TABLE = "train_robot"
    FORMER_DEFAULTS = {"shared_trunk": False}  # runs saved before the shared trunk became the default

    # --- the game
    scenarios: list[str] = field(default_factory=list)
    """Train over several scenarios at once (``["swarm4", "fig4", "random:m=2", ...]``): the worlds split
    evenly among them (one :class:`~navgame.envs.vec.RobotVecEnv` each, in a
    :class:`~navgame.envs.concat.ConcatVecEnv`), and the final evaluation runs on each; empty: ``scenario``
    alone."""
    obstacle_slots: int = 0
    """Observe this many obstacle slots, nearest first, phantoms in the empty ones
    (:func:`navgame.sim.observations.pad_robot_observations`; the model's zip records it, so ``ppo:PATH``
    plays any number of obstacles); 0: the largest ``m`` of :attr:`scenarios` when they are set, else the
    scenario's ``m`` in index order (the shipped swarm4 robots)."""
    adversary: str = "swarm,blocker"
    """Comma-separated adversary specs; each episode gets one, by its seed (bare names that are the
    scenario's own adversary get its options: see :func:`resolve_adversary`)."""
    speed_ratio: float = 3.0
    """The robot's speed cap is ``speed_ratio * v_obstacle_max`` of the scenario."""
    speed_ratios: list[float] | None = field(default_factory=lambda: [2.0, 3.0])
    """Per-episode speed ratios (RobotVecEnv's curriculum); ``None``: all at ``speed_ratio``."""
    ratio_range: list[float] | None = None
    """``[lo, hi]``: every episode draws its ratio log-uniformly from this range instead of ``ratios``."""
    horizon: int | None = 600
    """Episode length in steps during training (``None``: the scenario's); evaluation uses the scenario's."""
    progress_shaping: float = 1.0
    """Weight of the potential-based progress term (:func:`progress_shaping`; 0: off)."""
    phi_shaping: float = 0.0
    """RobotVecEnv's ``reward_shaping`` (potential-based on phi; 0: off)."""
    collision_penalty: float = 1.0
    """The robot's loss at a collision (a capture is worth 1); safe robots train with 10 or more."""
    nf_features: float = 0.0
    """The ``k`` of the navigation-function features (phi, direction of ``-grad phi``) appended to the
    observation; 0: none. Recorded in the model's zip, so ``ppo:PATH`` observes them too."""
    geometry_features: bool = False
    """Compute each obstacle's (and the boundary's) clearance, log clearance, direction away and closing speed
    inside the network from the plain observation (:class:`baselines.geometry.GeometryFeatures`; no
    navigation-function information). Stored in the model's zip by SB3."""
    init_model: str = ""
    """Start a fresh run from this robot's weights (a ``navgame train-robot`` ``model.zip`` of the same
    observation and network: the robot league's later rounds) instead of the warm start; empty: off."""
    imitate_k: float = 0.0
    """Warm start (fresh runs): behaviour-clone the navigation function at this ``k`` (its direction held over
    each step, :func:`training.imitation.collect_robot_demonstrations`) before PPO; 0: off."""
    imitate_samples: int = 200_000
    """Observation-action pairs of the warm start."""
    imitate_epochs: int = 10
    """Passes over them."""
    imitate_batch: int = 4096
    """Minibatch size of the warm start's first fit (smaller: more Adam steps per pass over the data). The
    DAgger rounds fit in minibatches of 4096 whatever this says (the recipe the shipped robots were trained
    with)."""
    imitate_near_weight: float = 0.0
    """Weight the warm start's pairs by ``1 + w exp(-c / 0.05)``, ``c`` the robot's clearance over rho0 (the
    observation's clearance slot): the clone's errors matter next to obstacles, where the teacher turns
    sharply; 0: unweighted."""
    imitate_rounds: int = 0
    """DAgger rounds after the first fit: the student drives, the navigation function labels, another
    ``imitate_samples`` pairs join the data and the student is fitted again."""
    safety_layer: float = 0.0
    """Train behind the navigation-function safety filter with this layer (units of rho0; 0: off); run the
    model as ``nfsafe:ppo:PATH,layer=L`` (:class:`navgame.policies.controllers.SafetyFilter`)."""
    # --- the run and PPO (defaults that differ from PPOConfig's)
    n_worlds: int = 32
    """Worlds simulated at once."""
    n_epochs: int = 4
    """Passes over each rollout (4 learn as well as 5 here, in less time: ``docs/performance.md``)."""
    shared_trunk: bool = True
    """The policy and the value share their hidden layers (``net_arch``: one MLP, two linear heads; with
    :attr:`geometry_features` the MLP reads the geometry layer) instead of one MLP each (the shipped robots'
    layout: their recipes say ``shared_trunk = false``)."""
    log_std_init: float = -0.5
    """Initial log standard deviation of the Gaussian policy."""
    # --- the final evaluation
    eval_episodes: int = 100
    """Episodes per (controller, adversary, ratio) cell of the final evaluation (0: skip it)."""
    eval_speed_ratios: list[float] = field(default_factory=lambda: [2.0, 3.0])
    """Speed ratios of the final evaluation."""
    eval_adversaries: list[str] = field(default_factory=lambda: ["swarm", "blocker"])
    """Adversaries of the final evaluation (resolved as :func:`resolve_adversary` says)."""

    def checks(self) -> dict[str, bool]:
        """:meth:`PPOConfig.checks` and this config's own fields."""
        return {
            **super().checks(),
            "eval_episodes": self.eval_episodes >= 0,
            "adversary": bool(split_specs(self.adversary)),
            "eval_speed_ratios": all(float(r) > 0 for r in self.eval_speed_ratios),
            "ratio_range": self.ratio_range is None
            or (len(self.ratio_range) == 2 and 0 < self.ratio_range[0] <= self.ratio_range[1]),
            "collision_penalty": self.collision_penalty >= 0,
            "nf_features": self.nf_features == 0 or self.nf_features >= 1,
            "safety_layer": 0 <= self.safety_layer < 1,
            "imitate_k": self.imitate_k == 0 or self.imitate_k >= 1,
            "imitate_samples": self.imitate_samples >= 1,
            "imitate_epochs": self.imitate_epochs >= 0,
            "imitate_rounds": self.imitate_rounds >= 0,
            "imitate_near_weight": self.imitate_near_weight >= 0,
            "imitate_batch": self.imitate_batch >= 1,
            "obstacle_slots": self.obstacle_slots >= 0,
        }

    def scenario_list(self) -> list[str]:
        """The scenarios of the run: :attr:`scenarios`, or ``[scenario]``."""
        return list(self.scenarios) or [self.scenario]

    def check_scenarios(self) -> None:
        """The scenarios exist, share their dimension ``n`` and each gets a world; else a one-line error."""

        names = self.scenario_list()
        dims = {name: scenarios.make(name).params.n for name in names}
        if len(set(dims.values())) > 1:
            raise ValueError(
                f"scenarios must all have the same dimension n, got {dims}: train one robot per n"
            )
        if self.n_worlds < len(names):
            raise ValueError(
                f"n_worlds ({self.n_worlds}) must be at least the number of scenarios ({len(names)}): raise it"
            )

    def slots(self) -> int | None:
        """The robot's obstacle slots (:attr:`obstacle_slots`; with several scenarios and 0, their largest
        ``m``); None: the scenario's ``m`` in index order."""
        if self.obstacle_slots:
            return self.obstacle_slots
        if not self.scenarios:
            return None

        return max(scenarios.make(name).params.m for name in self.scenarios)

    def observed(self) -> tuple[int, int]:
        """``(obstacles observed, n)``: the robot observation's obstacle count (:meth:`slots`, or the
        scenario's ``m``) and dimension, for :func:`navgame.sim.observations.robot_obs_layout`."""

        params = scenarios.make(self.scenario_list()[0]).params
        return self.slots() or params.m, params.n

    def extra_policy_kwargs(self) -> dict[str, Any]:
        """With :attr:`geometry_features`: the :class:`~baselines.geometry.GeometryFeatures` extractor for the
        scenario's ``m`` and ``n``."""
        if not self.geometry_features:
            return {}

        m, n = self.observed()
        return {"features_extractor_class": GeometryFeatures, "features_extractor_kwargs": {"m": m, "n": n}}

    def adversary_list(self) -> list[str]:
        """The adversary specs of :attr:`adversary`."""
        return split_specs(self.adversary)

    @classmethod
    def check_types(cls, kw: dict[str, Any], source: str) -> None:
        """The evaluation's settings are lists."""
        for key in ("eval_speed_ratios", "eval_adversaries", "scenarios"):
            if key in kw and not isinstance(kw[key], list):
                raise ConfigError(f"{source}: {key} must be a list, got {kw[key]!r}")
        if not all(isinstance(x, str) for x in kw.get("scenarios", [])):
            raise ConfigError(
                f"{source}: scenarios must be a list of scenario names, got {kw['scenarios']!r}"
            )


def resolve_adversary(spec: str, scenario: str) -> str:
    """A bare adversary name that is the scenario's own adversary gets the scenario's calibrated options.

    ``swarm4``'s swarm is ``swarm:nu1=3,nu2=5`` (the potential's minimum at 0.4 rho0); plain ``swarm`` there
    means that one, not the class defaults. Specs with options are used as given.
    """

    own = scenarios.make(scenario).adversary
    if ":" not in spec and own.partition(":")[0] == spec:
        return own
    return spec
