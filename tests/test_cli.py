"""The ``navgame`` command's failure paths: one line on stderr, exit status 2, no traceback, nothing left
behind; model files that are corrupt or made for another scenario; the numba notice; the seeds table."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from navgame.cli import main

ROOT = Path(__file__).resolve().parents[1]
ADVERSARY = ROOT / "training" / "models" / "ppo_swarm4_r3.zip"
ROBOT = ROOT / "baselines" / "models" / "ppo_robot_swarm4.zip"


def _one_line_error(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """Run ``navgame ARGV``: exit status 2, no traceback, and one error line, the last on stderr."""
    assert main(list(argv)) == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert "Traceback" not in err and lines and [ln for ln in lines if ": error: " in ln] == lines[-1:], err
    return lines[-1]


def _bench_config(tmp_path: Path, controller: str, adversary: str) -> str:
    f = tmp_path / "c.toml"
    f.write_text(f'name = "c"\ncontrollers = ["{controller}"]\nadversaries = ["{adversary}"]\n'
                 'scenarios = ["fig4"]\nspeed_ratios = [3.0]\nepisodes = 2\n')  # fmt: skip
    return str(f)


@pytest.mark.parametrize(
    "content", [b"not a model\n", ADVERSARY.read_bytes()[:1000]], ids=["junk", "truncated"]
)
@pytest.mark.parametrize("role", ["adversary", "controller"])
def test_bench_with_a_corrupt_model_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, role: str
) -> None:
    bad = tmp_path / "bad.zip"
    bad.write_bytes(content)
    spec = f"ppo:{bad}"
    cfg = _bench_config(tmp_path, spec if role == "controller" else "navfn:k=2",
                        spec if role == "adversary" else "static")  # fmt: skip
    line = _one_line_error(capsys, "bench", "--config", cfg, "--out", str(tmp_path / "o"), "--no-progress")
    assert str(bad) in line and "corrupt or truncated" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("role", ["adversary", "controller"])
def test_bench_with_a_model_of_another_scenario_names_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], role: str
) -> None:
    model = ADVERSARY if role == "adversary" else ROBOT
    if not model.is_file():
        pytest.skip("the shipped model is not there")
    spec = f"ppo:{model}"
    cfg = _bench_config(tmp_path, spec if role == "controller" else "navfn:k=2",
                        spec if role == "adversary" else "static")  # fmt: skip
    line = _one_line_error(capsys, "bench", "--config", cfg, "--out", str(tmp_path / "o"), "--no-progress",
                           "--jobs", "1")  # fmt: skip
    assert "trained for scenario 'swarm4' with 4 obstacles" in line and "2 obstacles in 2-D" in line


def test_unwritable_outputs_fail_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plain = tmp_path / "FILE"
    plain.write_text("")
    cases = [
        (["render", "fig4", "--out", str(plain / "x.png")], plain / "x.png", "--out"),
        (["render", "fig4", "--out", str(tmp_path / "new" / "x.png"), "--gif", str(plain / "a.gif")],
         tmp_path / "new", "--gif"),
        (["certify", "fig4", "--plot", "/sys/navgame-x.png"], Path("/sys/navgame-x.png"), "--plot"),
        (["certify", "fig4", "--json", str(plain / "c.json")], plain / "c.json", "--json"),
        (["train-robot", "--out", "/sys/navgame-rob"], Path("/sys/navgame-rob"), "/sys/navgame-rob"),
        (["train-adversary", "--out", "/sys/navgame-x"], Path("/sys/navgame-x"), "/sys/navgame-x"),
        (["train-adversary", "--out", str(plain / "run")], plain / "run", "FILE"),
        (["train-adversary", "--scenario", "nope", "--out", str(tmp_path / "r")], tmp_path / "r", "nope"),
    ]  # fmt: skip
    for argv, path, named in cases:
        line = _one_line_error(capsys, *argv)
        assert named in line, (argv, line)
        assert not path.exists(), argv  # no empty directories left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["FILE"]


def test_numba_notice_only_without_cached_kernels(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from navgame.cli import NUMBA_NOTICE, numba_compile_notice

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    assert numba_compile_notice(True) and capsys.readouterr().err.strip() == NUMBA_NOTICE
    assert not numba_compile_notice(False)  # a command that does not simulate
    (tmp_path / "cache" / "navgame" / "sim").mkdir(parents=True)
    (tmp_path / "cache" / "navgame" / "sim" / "kernel.step-1.py311.nbi").write_bytes(b"")
    assert not numba_compile_notice(True) and capsys.readouterr().err == ""


def test_the_commands_that_simulate_say_so_in_their_registration() -> None:
    """Each command's own registration says whether it runs numba kernels (the notice before a first
    compile), not a list of names in navgame.cli."""
    from navgame import registry
    from navgame.cli import LazyCommand

    def command(name: str) -> Any:
        cmd = registry.resolve("command", name)
        return cmd.load() if isinstance(cmd, LazyCommand) else cmd

    simulating = {e.name for e in registry.entries("command") if command(e.name).simulates}
    for name in ("bench", "evaluate", "reproduce", "render", "certify", "train-adversary", "train-robot",
                 "train-joint", "distill", "league", "robot-league"):  # fmt: skip
        assert name in simulating, name
    for name in ("list", "scenarios", "plot", "figures", "curves"):
        assert name not in simulating, name


def test_seed_table() -> None:
    from training.seeds import seed_table

    lines = seed_table({0: (10, 100), 1: (30, 100), 2: (0, 0)})
    assert lines[1].split()[:2] == ["0", "0.100"] and "[0.055, 0.174]" in lines[1]
    assert "not evaluated" in lines[3]
    assert lines[-1] == "2 seeds: mean 0.200, std 0.141, min-max 0.100-0.300"
