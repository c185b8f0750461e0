"""Environments over the batched simulator: PettingZoo (:mod:`~navgame.envs.pettingzoo`, obstacles as agents),
Gymnasium single-agent (:mod:`~navgame.envs.gym`, the robot as the agent; importing this package registers
its ids ``navgame/Robot-<scenario>-v0``) and SB3 VecEnvs (:mod:`~navgame.envs.vec`, several as one: :mod:`~navgame.envs.concat`)."""

from navgame.envs.gym import ENV_IDS, RobotEnv, register_envs
from navgame.envs.pettingzoo import NavGameParallelEnv, env, parallel_env

__all__ = ["ENV_IDS", "NavGameParallelEnv", "RobotEnv", "env", "parallel_env"]

register_envs()
