"""navgame.game."""
