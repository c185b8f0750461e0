"""navgame.viz."""
