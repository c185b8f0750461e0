"""PPO training for navgame: a training core shared by both trainers, and the adversary trainer.

=================================  =================================================================================
module                             its one job
=================================  =================================================================================
:mod:`training.config`             :class:`~training.config.PPOConfig` (the shared hyperparameters, one docstring
                                   a field) and config loading: TOML, a run's ``config.json``, command-line layers
:mod:`training.ppo`                PPO built from a config or resumed from a checkpoint; the learn loop with
                                   checkpoints, outcome logging and a progress bar
:mod:`training.runs`               the run directory: checkpoints, ``start_or_resume``, ``config.json`` (history,
                                   :func:`navgame.provenance.versions`, the benchmark version), shipping a model
:mod:`training.callbacks`          SB3 callbacks: checkpoints at rollout boundaries, periodic evaluation, outcome
                                   rates, tqdm progress
:mod:`training.evaluate`           adversaries against a robot and robots against adversaries, through
                                   :func:`navgame.game.rollout.rollout`, with Wilson intervals
:mod:`training.seeds`              one run per seed, here or as Ray tasks
:mod:`training.adversary`          ``navgame train-adversary``: its environment, ``train()`` and command
:mod:`training.adversary_config`   :class:`~training.adversary_config.TrainConfig`, its settings (= flags, TOML)
:mod:`training.teacher`            teacher labels along DAgger's mixed rollouts (``navgame distill``'s data)
:mod:`training.commands`           the commands' help lines and targets, which the ``navgame.commands`` entry points
                                   name (:class:`navgame.cli.LazyCommand`): ``navgame --help`` imports only this
=================================  =================================================================================

The robot trainer (``navgame train-robot``) is :mod:`baselines.train_robot`, on the same core. Imports point
one way: ``baselines`` may import ``training``, ``training`` never imports ``baselines``, and ``navgame``
imports neither. Modules import what they use at their top (torch and Stable-Baselines3 included): the
``navgame`` command imports a trainer's module only when that command is parsed, so ``navgame --help`` and
``navgame bench`` do not pay for them.
"""
