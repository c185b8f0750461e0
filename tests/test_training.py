"""PPO adversary training (training.adversary on the training core: training.config, .ppo, .runs, .callbacks,
.evaluate): config, CLI run, checkpoints, resume, the shipped model."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import pytest
import torch

from training.adversary_config import TrainConfig
from training.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "training" / "configs" / "tiny.toml"
MODELS = ROOT / "training" / "models"


def _args(*argv: str):  # type: ignore[no-untyped-def]
    from navgame.cli import build_parser

    return build_parser().parse_args(["train-adversary", *argv])


# ------------------------------------------------------------------------------------- config


def test_config_files_load() -> None:
    for f in (ROOT / "training" / "configs").glob("*.toml"):
        TrainConfig.from_toml(f)


def test_config_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("n_wolds = 4\n")
    with pytest.raises(ConfigError, match="unknown key.*n_wolds"):
        TrainConfig.from_toml(bad)
    bad.write_text("n_worlds = 'four'\n")
    with pytest.raises(ConfigError, match="n_worlds must be an integer"):
        TrainConfig.from_toml(bad)
    bad.write_text("n_worlds = [\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        TrainConfig.from_toml(bad)
    bad.write_text("gamma = 1.5\n")
    with pytest.raises(ConfigError, match="gamma"):
        TrainConfig.from_toml(bad)
    with pytest.raises(FileNotFoundError):
        TrainConfig.from_toml(tmp_path / "missing.toml")
    cfg = TrainConfig(speed_ratios=[2.0, 3.0])
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg
    assert TrainConfig().replace(speed_ratios="2,2.5").speed_ratios == [2.0, 2.5]
    # a renamed key reads under its former name, with a warning naming the new one; both names is an error
    bad.write_text("ratios = [2, 4]\n")
    with pytest.warns(FutureWarning, match="'ratios' is now 'speed_ratios'"):
        assert TrainConfig.from_toml(bad).speed_ratios == [2.0, 4.0]
    bad.write_text("ratios = [2]\nspeed_ratios = [2]\n")
    with pytest.raises(ConfigError, match="former name"):
        TrainConfig.from_toml(bad)


def test_wilson_interval() -> None:
    """Evaluation results carry navgame.bench.stats' Wilson intervals, as floats."""
    from training.evaluate import EvalResult

    def wilson_interval(k: int, n: int) -> tuple[float, float]:
        return EvalResult(n, k, n - k, 0, 1.0).capture_ci

    lo, hi = wilson_interval(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-3) and hi == pytest.approx(0.5962, abs=1e-3)
    assert wilson_interval(0, 100)[0] == 0.0 and wilson_interval(100, 100)[1] == pytest.approx(1.0)
    assert isinstance(lo, float) and EvalResult(100, 0, 100, 0, 1.0).collision_ci[1] == pytest.approx(1.0)


# ------------------------------------------------------------------------------- train, resume


@pytest.mark.slow
def test_seed_set_in_parallel_trains_each_seed_as_alone(tmp_path: Path) -> None:
    """``--seeds 0-1 --jobs 2`` trains the seeds in two worker processes; each seed's model is the one a run
    of that seed alone gives, bit for bit, and the set's table is printed."""
    from stable_baselines3 import PPO

    from training.adversary import run

    tiny = ("--config", str(TINY), "--timesteps", "128", "--eval-episodes", "2", "--no-progress")
    assert run(_args(*tiny, "--out", str(tmp_path / "set"), "--seeds", "0-1", "--jobs", "2")) == 0
    assert run(_args(*tiny, "--out", str(tmp_path / "alone"), "--seed", "1")) == 0
    a = PPO.load(tmp_path / "set" / "seed-1" / "model.zip").policy.state_dict()
    b = PPO.load(tmp_path / "alone" / "model.zip").policy.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert (tmp_path / "set" / "seed-0" / "model.zip").exists()
    with pytest.raises(ValueError, match="--jobs"):
        run(_args(*tiny, "--out", str(tmp_path / "bad"), "--seeds", "0-1", "--jobs", "0"))


def test_seed_set_refuses_to_mix_settings_into_its_runs(tmp_path: Path) -> None:
    """Rerunning ``--seeds`` over a set started with other settings (another flag, or other defaults) names
    them before any work instead of resuming or tabulating runs of another config; a larger budget is
    allowed, and ``--override`` applies the change (recorded in the run's history)."""
    from training.adversary import run

    tiny = ("--config", str(TINY), "--timesteps", "128", "--eval-episodes", "2", "--no-progress")
    out = tmp_path / "set"
    assert run(_args(*tiny, "--out", str(out), "--seeds", "0")) == 0
    before = (out / "seed-0" / "config.json").read_text()
    with pytest.raises(ValueError, match=r"seed-0.*n_epochs=2.*n_epochs=1.*--override"):
        run(_args(*tiny, "--n-epochs", "1", "--out", str(out), "--seeds", "0"))
    assert (out / "seed-0" / "config.json").read_text() == before and not (out / "seed-1").exists()
    assert run(_args(*tiny[:2], "--timesteps", "256", *tiny[4:], "--out", str(out), "--seeds", "0")) == 0
    assert run(_args(*tiny, "--n-epochs", "1", "--override", "--out", str(out), "--seeds", "0-1")) == 0
    assert json.loads((out / "seed-1" / "config.json").read_text())["config"]["n_epochs"] == 1


def test_train_resume_and_load_as_adversary(tmp_path: Path) -> None:
    from stable_baselines3 import PPO

    from navgame import provenance
    from navgame.policies import make_adversary
    from navgame.policies.learned import PolicyAdversary
    from training.adversary import run
    from training.evaluate import evaluate_adversary
    from training.runs import latest_checkpoint

    out = tmp_path / "run"
    # rollout = n_steps 16 x (2 worlds x 4 obstacles) = 128 timesteps; 200 -> stops at 256 ("interrupted")
    assert run(_args("--config", str(TINY), "--timesteps", "200", "--out", str(out), "--no-progress")) == 0
    assert (out / "model.zip").exists() and (out / "tb").is_dir()
    assert latest_checkpoint(out) == out / "checkpoints" / "rl_model_256_steps.zip"
    meta = json.loads((out / "config.json").read_text())
    assert meta["config"]["n_worlds"] == 2 and meta["config"]["timesteps"] == 200
    assert meta["final_timesteps"] == 256 and meta["rollout_timesteps"] == 128
    assert "stable-baselines3" in meta["versions"] and meta["command"].startswith("navgame train-adversary")
    assert meta["benchmark_version"] == provenance.BENCHMARK_VERSION
    assert (out / "eval.csv").read_text().count("\n") >= 2

    # the same --out without --resume refuses to overwrite
    with pytest.raises(ValueError, match="--resume"):
        run(_args("--config", str(TINY), "--out", str(out), "--no-progress"))

    # resume to the full budget: continues from 256, the total stays 512
    assert run(_args("--timesteps", "512", "--out", str(out), "--resume", "--no-progress")) == 0
    model = PPO.load(str(out / "model.zip"), device="cpu")
    assert model.num_timesteps == 512
    names = sorted(p.name for p in (out / "checkpoints").iterdir())
    assert "rl_model_384_steps.zip" in names and "rl_model_512_steps.zip" in names
    meta = json.loads((out / "config.json").read_text())
    assert meta["final_timesteps"] == 512 and meta["config"]["horizon"] == 60  # the run's own config kept
    assert [h["start_timesteps"] for h in meta["history"]] == [0, 256]

    adv = make_adversary(f"ppo:{out / 'model.zip'}")
    assert isinstance(adv, PolicyAdversary)
    res = evaluate_adversary(adv, "swarm4", 3.0, episodes=3, seed=0, horizon=20)
    assert res.episodes == 3 and res.captures + res.collisions + res.timeouts == 3


def test_missing_checkpoint_and_corrupt_config(tmp_path: Path) -> None:
    from navgame.policies import make_adversary
    from training.adversary import run

    with pytest.raises(FileNotFoundError, match="no PPO model .*navgame train-adversary"):
        make_adversary(f"ppo:{tmp_path / 'nope' / 'model.zip'}")
    with pytest.raises(FileNotFoundError, match="no checkpoint in"):
        run(_args("--out", str(tmp_path / "empty"), "--resume", "--no-progress"))
    out = tmp_path / "corrupt"
    (out / "checkpoints").mkdir(parents=True)
    (out / "checkpoints" / "rl_model_128_steps.zip").write_bytes(b"")
    (out / "config.json").write_text("{ not json")
    with pytest.raises(ValueError, match="corrupt"):
        run(_args("--out", str(out), "--resume", "--no-progress"))


def test_cli_reports_errors_cleanly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from navgame.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("learning_rat = 1e-3\n")
    assert main(["train-adversary", "--config", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "unknown key" in capsys.readouterr().err


def test_supersuit_path_trains(tmp_path: Path) -> None:
    pytest.importorskip("supersuit")
    pytest.importorskip("navgame.envs.pettingzoo")
    from training.adversary import run

    out = tmp_path / "ss"
    assert run(_args("--config", str(TINY), "--path", "supersuit", "--out", str(out), "--no-progress")) == 0
    assert (out / "model.zip").exists()


# ------------------------------------------------------------------------------ shipped model


def test_adversaries_are_shipped() -> None:
    assert sorted(MODELS.glob("*.json")), "no shipped model in training/models"


@pytest.mark.slow
@pytest.mark.parametrize("card", sorted(MODELS.glob("*.json")), ids=lambda p: p.stem)
def test_shipped_model_reproduces_its_capture_rate(card: Path) -> None:
    """Every shipped adversary (one test each, so the workers share them), re-evaluated on the first 50 of the
    held-out starts its .json reports, captures as many times as a draw of 50 of those starts could: inside the
    99.9 % hypergeometric interval of its reported count (against the robot it was trained to beat); one that
    claims to beat its baseline does, on those 50 starts."""
    from scipy.stats import hypergeom

    from training.evaluate import evaluate_adversary

    meta = json.loads(card.read_text())
    model = MODELS / meta["model"]
    assert model.exists() and model.stat().st_size <= 1 << 20  # at most 1 MiB
    ev, n = meta["evaluation"], 50
    res = evaluate_adversary(
        f"ppo:{model}", meta["scenario"], meta["speed_ratio"], episodes=n, seed=ev["seed"],
        robot=meta.get("robot"), **meta.get("evaluation_overrides", {}),
    )  # fmt: skip
    draw = hypergeom(ev["episodes"], ev["captures"], n)
    lo, hi = draw.ppf(0.0005), draw.ppf(0.9995)
    assert lo <= res.captures <= hi, (card.name, res.summary(), (lo, hi))
    if meta.get("beats_baseline"):
        assert res.capture_rate < ev["baseline"]["capture_ci95"][0]


# ------------------------------------------------------------------------- interruption, --resume checks


@pytest.mark.slow
def test_sigint_keeps_a_checkpoint_and_resume_reaches_the_same_total(tmp_path: Path) -> None:
    """Ctrl-C in a 20,000-step run: a checkpoint at the interruption (no periodic one is due), one line with
    the resume command, exit 130; ``--resume`` then reaches the planned total."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from stable_baselines3 import PPO

    from navgame.cli import main
    from training.runs import latest_checkpoint

    cfg = tmp_path / "c.toml"
    keep = [
        ln for ln in TINY.read_text().splitlines() if not ln.startswith(("timesteps", "checkpoint_every"))
    ]
    cfg.write_text("\n".join(keep) + "\ntimesteps = 20000\ncheckpoint_every = 1000000\n")
    out = tmp_path / "run"
    # a child started in the background ignores SIGINT: restore Python's handler there
    child = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
             "from navgame.cli import main; sys.exit(main(sys.argv[1:]))")  # fmt: skip
    p = subprocess.Popen(
        [sys.executable, "-c", child, "train-adversary", "--config", str(cfg), "--out", str(out), "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    t0 = time.time()
    while not (out / "tb").is_dir() and p.poll() is None and time.time() - t0 < 300:
        time.sleep(0.05)
    time.sleep(1.0)  # a few rollouts into the learn loop
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    lines = [ln for ln in err.splitlines() if not ln.startswith("compiling numba")]
    ckpt = latest_checkpoint(out)
    assert ckpt is not None and len(lines) == 1 and "Traceback" not in err, err
    kept = int(ckpt.name.split("_")[2])
    assert 0 < kept < 20096 and kept % 128 == 0  # on a rollout boundary
    assert lines[0] == (f"navgame train-adversary: interrupted at {kept} of 20096 timesteps; kept {ckpt} "
                        f"(model, optimizer state); resume with: navgame train-adversary --out {out} --resume")  # fmt: skip
    assert PPO.load(str(ckpt), device="cpu").num_timesteps == kept
    assert main(["train-adversary", "--out", str(out), "--resume", "--no-progress"]) == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["final_timesteps"] == 20096
    assert [h["start_timesteps"] for h in meta["history"]] == [0, kept]
    assert meta["history"][0]["interrupted_at"] == kept
    assert meta["history"][1]["command"] == f"navgame train-adversary --out {out} --resume"


def test_resume_with_a_changed_config_refuses_unless_override(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from navgame.cli import main

    out = tmp_path / "run"
    assert main(["train-adversary", "--config", str(TINY), "--out", str(out), "--no-progress"]) == 0
    for flags, key in (
        (["--speed-ratio", "2"], "speed_ratio=3.0"),
        (["--scenario", "fig4"], "scenario='swarm4'"),
    ):
        capsys.readouterr()
        assert main(["train-adversary", "--out", str(out), "--resume", *flags]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and key in err and "--override" in err, err
    # an obstacle count that changes cannot be applied even with --override: said in one line, not by SB3
    assert main(["train-adversary", "--out", str(out), "--resume", "--override", "--scenario", "fig4"]) == 2
    assert "cannot change in a resumed run" in capsys.readouterr().err
    argv = [
        "--out",
        str(out),
        "--resume",
        "--override",
        "--speed-ratio",
        "2",
        "--timesteps",
        "512",
        "--no-progress",
    ]
    assert main(["train-adversary", *argv]) == 0
    meta = json.loads((out / "config.json").read_text())
    assert meta["config"]["speed_ratio"] == 2.0 and meta["final_timesteps"] == 512
    last = meta["history"][-1]
    assert last["changed"] == {"speed_ratio": [3.0, 2.0], "timesteps": [300, 512]}
    assert "--resume --override" in last["command"] and "--speed-ratio 2.0" in last["command"]


def test_compact_model_keeps_the_policy_and_drops_adams_moments(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import gymnasium as gym
    import numpy as np
    from stable_baselines3 import PPO

    from training.runs import compact_model

    model = PPO("MlpPolicy", gym.make("CartPole-v1"), n_steps=64, batch_size=64, n_epochs=1, seed=0,
                policy_kwargs={"net_arch": [128, 128]}, device="cpu")  # fmt: skip
    model.learn(64)  # Adam has moments now
    model.navgame_residual = {"base": "cage", "scale": 0.5}  # attributes navgame keeps in the zip survive
    src, dest = tmp_path / "m.zip", tmp_path / "c.zip"
    model.save(src)
    compact_model(src, dest)
    assert dest.stat().st_size < 0.6 * src.stat().st_size
    a, b = PPO.load(src, device="cpu"), PPO.load(dest, device="cpu")
    x = np.random.default_rng(0).uniform(-1, 1, (64, 4)).astype(np.float32)
    np.testing.assert_array_equal(a.predict(x, deterministic=True)[0], b.predict(x, deterministic=True)[0])
    assert b.navgame_residual == {"base": "cage", "scale": 0.5}


def test_tensor_rollout_buffer_gives_sb3s_minibatches() -> None:
    """The trainers' rollout buffer yields SB3's own minibatches (the same rows, order and values) from the
    same rollout and the same permutation seed, rollout after rollout."""
    import numpy as np
    import torch
    from gymnasium import spaces
    from stable_baselines3.common.buffers import RolloutBuffer

    from training.ppo import TensorRolloutBuffer

    obs_space = spaces.Box(-np.inf, np.inf, (5,), np.float32)
    act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    bufs = [cls(16, obs_space, act_space, n_envs=3) for cls in (RolloutBuffer, TensorRolloutBuffer)]
    rng = np.random.default_rng(0)
    for _ in range(2):  # a second rollout must not reuse the first one's tensors
        for b in bufs:
            b.reset()
        for _ in range(16):
            step = (rng.normal(size=(3, 5)), rng.normal(size=(3, 2)), rng.normal(size=3), rng.random(3) < 0.1)
            value, logp = torch.as_tensor(rng.normal(size=3)), torch.as_tensor(rng.normal(size=3))
            for b in bufs:
                b.add(*step, value, logp)
        for b in bufs:
            b.compute_returns_and_advantage(torch.zeros(3), np.zeros(3, dtype=bool))
        batches = []
        for b in bufs:
            np.random.seed(7)  # noqa: NPY002 (SB3 permutes with the legacy global generator)
            batches.append(list(b.get(10)))
        assert len(batches[0]) == len(batches[1]) == 5
        for ours, sb3 in zip(batches[1], batches[0], strict=True):
            for a, c in zip(ours, sb3, strict=True):
                assert a.dtype == c.dtype and torch.equal(a, c)


def test_shared_trunk_is_one_mlp_that_both_heads_read() -> None:
    """``shared_trunk``: the policy mean and the value are linear functions of one hidden layer (recomputed
    here from the weights), and the network has one MLP's parameters, not two."""
    import numpy as np
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy

    from training.ppo import policy_kwargs

    kw = policy_kwargs(TrainConfig(shared_trunk=True, net_arch=[16, 8]))
    kw.pop("optimizer_kwargs")
    obs_space = spaces.Box(-np.inf, np.inf, (5,), np.float32)
    pol = ActorCriticPolicy(obs_space, spaces.Box(-1.0, 1.0, (2,), np.float32), lambda _: 3e-4, **kw)
    n_params = sum(p.numel() for p in pol.parameters())
    assert n_params == (5 * 16 + 16) + (16 * 8 + 8) + (8 * 2 + 2) + (8 + 1) + 2  # trunk, heads, log std
    linears = [m for m in pol.features_extractor.modules() if isinstance(m, torch.nn.Linear)]
    x = torch.as_tensor(np.random.default_rng(0).normal(size=(7, 5)), dtype=torch.float32)
    h = x
    for lin in linears:
        h = torch.relu(h @ lin.weight.T + lin.bias)
    with torch.no_grad():
        mean = pol.get_distribution(x).distribution.mean
        value = pol.predict_values(x)
        torch.testing.assert_close(mean, h @ pol.action_net.weight.T + pol.action_net.bias)
        torch.testing.assert_close(value, h @ pol.value_net.weight.T + pol.value_net.bias)


def test_shared_trunk_reads_a_trainers_own_features_extractor() -> None:
    """With the robot's geometry layer the shared trunk is that layer, then one MLP both heads read: the
    policy mean and the value recomputed from the layer's output and the weights, and the layer is found
    where the init-model check looks for it."""
    import numpy as np
    from gymnasium import spaces
    from stable_baselines3.common.policies import ActorCriticPolicy

    from baselines.geometry import GeometryFeatures, geometry_dim
    from baselines.robot_config import RobotTrainConfig
    from navgame.game.scenarios import make
    from navgame.sim.observations import robot_obs_dim
    from training.ppo import SharedTrunk, features_extractor, policy_kwargs, trunk_arch

    cfg = RobotTrainConfig(geometry_features=True, shared_trunk=True, net_arch=[16, 8])
    kw = policy_kwargs(cfg)
    kw.pop("optimizer_kwargs")
    params = make("swarm4").params
    d = robot_obs_dim(params)
    obs_space = spaces.Box(-np.inf, np.inf, (d,), np.float32)
    pol = ActorCriticPolicy(obs_space, spaces.Box(-1.0, 1.0, (2,), np.float32), lambda _: 3e-4, **kw)
    assert isinstance(pol.features_extractor, SharedTrunk) and pol.share_features_extractor
    geo = features_extractor(pol)
    assert isinstance(geo, GeometryFeatures) and trunk_arch(pol) == [16, 8]
    width = d + geometry_dim(params.m, params.n)
    n_params = sum(p.numel() for p in pol.parameters())
    assert n_params == (width * 16 + 16) + (16 * 8 + 8) + (8 * 2 + 2) + (8 + 1) + 2  # trunk, heads, log std
    rng = np.random.default_rng(0)
    x = torch.as_tensor(rng.uniform(-0.5, 0.5, size=(7, d)), dtype=torch.float32)
    h = GeometryFeatures(obs_space, params.m, params.n)(x)
    for lin in [m for m in pol.features_extractor.modules() if isinstance(m, torch.nn.Linear)]:
        h = torch.relu(h @ lin.weight.T + lin.bias)
    with torch.no_grad():
        torch.testing.assert_close(
            pol.get_distribution(x).distribution.mean, h @ pol.action_net.weight.T + pol.action_net.bias
        )
        torch.testing.assert_close(pol.predict_values(x), h @ pol.value_net.weight.T + pol.value_net.bias)


def test_navppo_trains_as_sb3s_ppo() -> None:
    """The trainers' PPO (episode statistics read from finished slots only, distributions unchecked as inside
    ``learn``) trains exactly as SB3's PPO from the same seed on the same env: the same weights bit for bit
    and the same episode statistics, over rollouts in which episodes end."""
    from stable_baselines3 import PPO

    from training.adversary import make_env
    from training.ppo import NavPPO, policy_kwargs, unchecked_distributions

    cfg = TrainConfig(n_worlds=4, n_steps=64, batch_size=128, n_epochs=2, horizon=40, seed=3)
    models = []
    for cls in (PPO, NavPPO):
        model = cls(
            "MlpPolicy",
            make_env(cfg),
            n_steps=cfg.n_steps,
            batch_size=cfg.batch_size,
            n_epochs=cfg.n_epochs,
            policy_kwargs=policy_kwargs(cfg),
            seed=0,
            device="cpu",
        )
        checked = torch.distributions.Distribution._validate_args
        with unchecked_distributions() if cls is NavPPO else contextlib.nullcontext():
            model.learn(3 * cfg.n_steps * model.n_envs)
        assert torch.distributions.Distribution._validate_args == checked  # restored
        models.append(model)
    sb3, ours = models
    assert len(sb3.ep_info_buffer) >= 4, "episodes ended in the rollouts"

    def stats(m: PPO) -> list[dict[str, float]]:  # "t" is wall-clock time since the start
        return [{k: v for k, v in ep.items() if k != "t"} for ep in m.ep_info_buffer]

    assert stats(ours) == stats(sb3)
    for (name, a), (_, b) in zip(
        sb3.policy.state_dict().items(), ours.policy.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), name


def test_a_diverged_update_stops_training_with_one_line() -> None:
    """An update that leaves non-finite weights raises the trainers' one-line error (a ValueError naming the
    timestep and the fix) instead of training on, and checkpointing, NaN weights."""
    from training.adversary import make_env
    from training.ppo import NavPPO, policy_kwargs, unchecked_distributions

    cfg = TrainConfig(n_worlds=2, n_steps=16, batch_size=32, n_epochs=1, seed=0)
    model = NavPPO(
        "MlpPolicy", make_env(cfg), n_steps=16, batch_size=32, n_epochs=1, policy_kwargs=policy_kwargs(cfg)
    )
    model.learn(16 * model.n_envs)  # a healthy update passes the check
    with torch.no_grad():
        next(model.policy.action_net.parameters())[0, 0] = float("nan")
    with unchecked_distributions(), pytest.raises(ValueError, match="diverged.*--resume"):
        model.train()
