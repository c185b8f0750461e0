"""navgame.core."""
