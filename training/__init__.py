"""SB3 PPO training of adversarial obstacles (``navgame train-adversary``): configs, checkpoints, logs.

See :mod:`training.adversary` for the script and :mod:`training.config` for its hyperparameters.
"""
