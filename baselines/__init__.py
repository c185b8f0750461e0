"""Robot controllers to compare with the navigation function.

==============================  =============================================================================
module                          what it provides
==============================  =============================================================================
:mod:`baselines.orca`           :class:`~baselines.orca.ORCAController`: ORCA (RVO2 via the ``pyrvo`` wheel),
                                ``make_controller("orca")``
:mod:`baselines.ppo_robot`      :class:`~baselines.ppo_robot.PPORobotController`: an SB3 PPO robot,
                                ``make_controller("ppo:PATH")``
:mod:`baselines.train_robot`    ``navgame train-robot``: trains the PPO robot against scripted obstacles
:mod:`baselines.robot_config`   :class:`~baselines.robot_config.RobotTrainConfig`: its settings (= flags, TOML)
:mod:`baselines.robot_env`      its environment: RobotVecEnv with an adversary mix and progress shaping
``baselines/models/``           the shipped PPO robot (``ppo_robot_swarm4.zip``) with its provenance json
==============================  =============================================================================

The analytic baselines (Khatib's potential field, greedy pursuit) run inside the simulator's kernel and live
in :mod:`navgame.policies.controllers`.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["MODELS_DIR", "SHIPPED_ROBOT"]

MODELS_DIR = Path(__file__).resolve().parent / "models"
"""Folder of the shipped models."""

SHIPPED_ROBOT = MODELS_DIR / "ppo_robot_swarm4.zip"
"""The shipped PPO robot, trained on ``swarm4`` against the swarming and blocking adversaries."""
