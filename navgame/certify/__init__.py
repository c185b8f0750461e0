"""navgame.certify."""
