"""navgame.envs."""
