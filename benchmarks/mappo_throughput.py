"""Joint-adversary PPO throughput: navgame's trainer (SB3) against torchrl's MAPPO on the same game, in one run.

The learned red team's PPO stage (``navgame train-joint``) is Stable-Baselines3's PPO on a joint policy whose
value sees the whole world (a centralised critic, MAPPO's; ``navgame.policies.joint_net``). SB3 has no
multi-agent PPO of its own; torchrl has one (``torchrl.objectives.multiagent.MAPPOLoss``, Yu et al. 2022), the
engine of BenchMARL. This script times both on one task, swarm4 against navfn k = 10 at speed ratio 2 (4
obstacles, horizon 1200), on one CPU thread, in agent-steps per second (one obstacle of one world for one
step), rollouts and PPO updates together:

* **navgame train-joint**: :meth:`training.joint_ppo.JointTrainer.open_model` and :func:`training.ppo.learn` (what a
  ``navgame train-joint`` run does but its evaluations) with the distilled joint model
  (``training/models/redteam_joint_distilled.zip``) on ``--worlds`` worlds of :class:`navgame.envs.vec.ObstacleVecEnv`
  in joint mode; its settings (``n_steps`` 256, minibatches of 2,048 world-steps, 4 epochs).
* **torchrl MAPPO**: the recipe of torchrl's ``examples/multiagent/mappo_ippo.py`` on navgame's PettingZoo
  env: ``PettingZooWrapper`` in a ``SerialEnv`` of ``--worlds`` copies, a ``MultiAgentMLP`` actor (shared
  parameters, each obstacle its own observation, [64, 64] ReLU, a tanh-Normal) and a centralised
  ``MultiAgentMLP`` critic (every obstacle's observation), ``MAPPOLoss`` with GAE, torchrl's ``Collector``,
  the same rollout length, minibatch and epochs as the SB3 run.

The networks differ (the shipped joint deep-set network has 63k parameters, torchrl's actor and critic MLPs
6k and 9k: the recipe's own), so this compares the training loops on this game, the environment path
included, not networks; the first iteration of each is dropped (warm-up). Run it with nothing else on the machine, and compare the ratio, which this
machine's speed drift (up to 2x over minutes) leaves alone::

    OMP_NUM_THREADS=1 python benchmarks/mappo_throughput.py [--worlds 16] [--iters 3] [--repeats 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SCENARIO, ROBOT, RATIO, HORIZON = "swarm4", "navfn:k=10", 2.0, 1200
N_STEPS, BATCH, EPOCHS = 256, 2048, 4


def navgame_joint(worlds: int, iters: int) -> float:
    """Agent-steps per second of ``navgame train-joint``'s training loop (rollouts and updates)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from training.joint_ppo import TRAINER, JointPPOConfig
    from training.ppo import learn

    cfg = JointPPOConfig(
        init=str(ROOT / "training" / "models" / "redteam_joint_distilled.zip"),
        scenarios=SCENARIO,
        robots=ROBOT,
        ratio_range=[RATIO, RATIO],
        horizon=HORIZON,
        n_worlds=worlds,
        n_steps=N_STEPS,
        batch_size=BATCH,
        n_epochs=EPOCHS,
        critic_warmup=0,
        timesteps=N_STEPS * worlds * (iters + 1),
        checkpoint_every=10**12,
    )

    class Starts(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.t: list[float] = []

        def _on_rollout_start(self) -> None:
            self.t.append(time.perf_counter())

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self.t.append(time.perf_counter())

    with tempfile.TemporaryDirectory() as tmp:
        model, _ = TRAINER.open_model(cfg, Path(tmp), None)
        starts = Starts()
        learn(model, cfg, Path(tmp), [starts], tb_log_name="bench")
    m = 4  # swarm4's obstacles: the agents of one world-step
    return N_STEPS * worlds * m * iters / (starts.t[-1] - starts.t[1])


def torchrl_mappo(worlds: int, iters: int) -> float:
    """Agent-steps per second of torchrl's MAPPO recipe on navgame's PettingZoo env (module docstring)."""
    import torch
    from tensordict.nn import TensorDictModule
    from tensordict.nn.distributions import NormalParamExtractor
    from torch import nn
    from torchrl.data import LazyTensorStorage, ReplayBuffer
    from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
    from torchrl.envs import PettingZooWrapper, SerialEnv
    from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal
    from torchrl.objectives import ValueEstimators
    from torchrl.objectives.multiagent import MAPPOLoss

    try:  # torchrl >= 0.14 renamed SyncDataCollector to Collector
        from torchrl.collectors import Collector
    except ImportError:  # pragma: no cover - older torchrl
        from torchrl.collectors import SyncDataCollector as Collector

    from navgame.envs import parallel_env

    def make() -> Any:
        pe = parallel_env(SCENARIO, controller=ROBOT, speed_ratio=RATIO, max_steps=HORIZON)
        return PettingZooWrapper(env=pe, return_state=False)

    env = SerialEnv(worlds, make)
    group = "obstacle"
    n_agents, obs_dim = env.observation_spec[group, "observation"].shape[-2:]  # (worlds, agents, d)
    act_spec = env.full_action_spec[group, "action"]
    act_dim = act_spec.shape[-1]

    def mlp(n_in: int, n_out: int, centralized: bool) -> nn.Module:
        return MultiAgentMLP(n_in, n_out, n_agents, centralized=centralized, share_params=True, depth=2,
                             num_cells=64, activation_class=nn.ReLU)  # fmt: skip

    actor_net = nn.Sequential(mlp(obs_dim, 2 * act_dim, False), NormalParamExtractor())
    actor = ProbabilisticActor(
        TensorDictModule(
            actor_net, in_keys=[(group, "observation")], out_keys=[(group, "loc"), (group, "scale")]
        ),
        spec=act_spec,
        in_keys=[(group, "loc"), (group, "scale")],
        out_keys=[(group, "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": act_spec.space.low, "high": act_spec.space.high},
        return_log_prob=True,
    )
    critic = TensorDictModule(
        mlp(obs_dim, 1, True), in_keys=[(group, "observation")], out_keys=[(group, "state_value")]
    )
    frames = N_STEPS * worlds
    collector = Collector(
        env,
        actor,
        frames_per_batch=frames,
        total_frames=frames * (iters + 1),
        auto_register_policy_transforms=False,
    )
    loss = MAPPOLoss(actor_network=actor, critic_network=critic, clip_epsilon=0.2, entropy_coeff=0.0)
    loss.set_keys(
        reward=(group, "reward"),
        action=(group, "action"),
        value=(group, "state_value"),
        done=(group, "done"),
        terminated=(group, "terminated"),
    )
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    optim = torch.optim.Adam(loss.parameters(), 3e-4)
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(frames), sampler=SamplerWithoutReplacement(), batch_size=BATCH
    )
    marks: list[float] = []  # the end of each iteration (its rollout, then its update)
    for td in collector:
        with torch.no_grad():
            loss.value_estimator(
                td, params=loss.critic_network_params, target_params=loss.target_critic_network_params
            )
        buffer.extend(td.reshape(-1))
        for _ in range(EPOCHS):
            for _ in range(frames // BATCH):
                out = loss(buffer.sample())
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                optim.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 0.5)
                optim.step()
        collector.update_policy_weights_()
        marks.append(time.perf_counter())
    collector.shutdown()
    # iteration 0 (before marks[0]) is the warm-up
    return frames * n_agents * (len(marks) - 1) / (marks[-1] - marks[0])


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # before torch is imported (below): a user setting wins
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", type=int, default=16, help="worlds (environment copies) in each rollout")
    ap.add_argument("--iters", type=int, default=3, help="measured PPO iterations (after one warm-up)")
    ap.add_argument("--repeats", type=int, default=2, help="rounds over the two (the median is shown)")
    a = ap.parse_args(argv)
    try:
        import torchrl  # noqa: F401
    except ImportError:
        print(
            "mappo_throughput.py: needs torchrl: pip install -c constraints.txt -e '.[torchrl]'",
            file=sys.stderr,
        )
        return 1
    import warnings

    import numpy as np
    import torch

    warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")
    torch.set_num_threads(1)
    sys.path.insert(0, str(ROOT))  # training/ from a checkout
    runs: dict[str, list[float]] = {"navgame train-joint (SB3)": [], "torchrl MAPPO": []}
    for _ in range(a.repeats):
        runs["navgame train-joint (SB3)"].append(navgame_joint(a.worlds, a.iters))
        runs["torchrl MAPPO"].append(torchrl_mappo(a.worlds, a.iters))
        print("  " + ", ".join(f"{k}: {v[-1]:,.0f}" for k, v in runs.items()), flush=True)
    med = {k: float(np.median(v)) for k, v in runs.items()}
    print(f"agent-steps per second (wall-clock), median of {a.repeats} rounds, {a.worlds} worlds, {SCENARIO} "
          f"vs {ROBOT}, ratio {RATIO:g}:")  # fmt: skip
    for k, v in med.items():
        print(f"  {k:28s} {v:10,.0f}")
    ours, theirs = med["navgame train-joint (SB3)"], med["torchrl MAPPO"]
    print(f"navgame train-joint / torchrl MAPPO: {ours / theirs:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
