"""navgame.bench."""
