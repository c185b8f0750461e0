"""``navgame`` imports only the command it runs: ``navgame --help``, ``navgame list`` and ``navgame bench
--help`` import no trainer (nor torch, nor Stable-Baselines3); a plug-in command is listed by the help line of
its :class:`~navgame.cli.LazyCommand`; ``navgame --version``.

The import checks run ``navgame`` in a fresh interpreter (``sys.modules`` of this test process holds whatever
other tests imported) and read its ``sys.modules`` at exit. They need the installed metadata of this tree:
the ``navgame.commands`` entry points name ``training.commands`` / ``baselines.commands`` (reinstall with
``pip install -e .`` after a change of ``pyproject.toml``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import navgame
from navgame import provenance, registry
from navgame.cli import VERSION, Command, LazyCommand, build_parser, main

ROOT = Path(__file__).resolve().parents[1]

_WRAPPER = """
import json, sys
sys.argv = ["navgame", *sys.argv[1:]]
from navgame.cli import main
try:
    main()
except SystemExit:
    pass
print("MODULES=" + json.dumps(sorted(sys.modules)))
"""

HEAVY = {"torch", "stable_baselines3", "tensorboard"}
TRAINERS = {
    "training.adversary",
    "training.league",
    "training.curves",
    "training.ppo",
    "training.callbacks",
    "baselines.train_robot",
    "baselines.robot_league",
}


def _imported(*argv: str) -> set[str]:
    """The modules a fresh ``navgame ARGV`` has imported when it exits."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run(
        [sys.executable, "-c", _WRAPPER, *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=300,
    )
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("MODULES=")]
    assert line, proc.stdout + proc.stderr
    return set(json.loads(line[-1].removeprefix("MODULES=")))


def test_entry_points_name_lazy_commands() -> None:
    """Every command of ``training`` and ``baselines`` is registered through a descriptor module, under the
    names it always had."""
    eps = {ep.name: ep.value for ep in metadata.entry_points(group="navgame.commands")}
    ours = {k: v for k, v in eps.items() if v.split(".")[0] in ("training", "baselines")}
    assert set(ours) == {
        "train-adversary",
        "train-robot",
        "league",
        "robot-league",
        "curves",
        "distill",
        "train-joint",
    }, (
        "reinstall this tree (pip install -e .): its entry points are not the installed ones",
        eps,
    )
    for name, value in ours.items():
        assert value.split(":")[0] in ("training.commands", "baselines.commands"), (name, value)
        lazy = registry.resolve("command", name)
        assert isinstance(lazy, LazyCommand) and lazy.help
        cmd = lazy.load()
        assert isinstance(cmd, Command) and cmd.help == lazy.help  # one help line, shown before and after


def test_top_level_help_imports_no_command() -> None:
    mods = _imported("--help")
    assert not mods & HEAVY, sorted(mods & HEAVY)
    plugin = {m for m in mods if m.split(".")[0] in ("training", "baselines")}
    assert plugin <= {"training", "training.commands", "baselines", "baselines.commands"}, sorted(plugin)
    assert not [m for m in mods if m.startswith("navgame.cli.")], "a command module was imported for --help"
    assert "numba" not in mods and "matplotlib" not in mods


@pytest.mark.parametrize("argv", [("list",), ("bench", "--help"), ("scenarios",)])
def test_listing_and_bench_help_import_no_trainer(argv: tuple[str, ...]) -> None:
    mods = _imported(*argv)
    assert not mods & (HEAVY | TRAINERS), sorted(mods & (HEAVY | TRAINERS))


def test_a_plugin_command_imports_itself_only() -> None:
    mods = _imported("train-robot", "--help")
    assert "baselines.train_robot" in mods
    others = TRAINERS - {"baselines.train_robot", "training.ppo", "training.callbacks"}
    assert not mods & others, sorted(mods & others)


def test_parsing_a_plugin_command_line_loads_it() -> None:
    """``build_parser()`` lists every command; parsing one adds its arguments (as tests and scripts use it)."""
    args = build_parser().parse_args(["train-adversary", "--out", "x", "--timesteps", "5"])
    assert args.timesteps == 5 and isinstance(args._command, Command)


def test_a_broken_lazy_command_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A descriptor whose target does not import is listed by its help line and fails in one line when run;
    the other commands are untouched."""
    registry.names("command")  # entry points first, so the monkeypatched entry is removed afterwards
    entry = registry.Entry("command", "broken", LazyCommand("a broken plug-in", "no_such_module:COMMAND"))
    monkeypatch.setitem(registry._REG["command"], "broken", entry)
    assert "a broken plug-in" in build_parser().format_help()
    capsys.readouterr()
    assert main(["broken"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("navgame broken: unavailable (cannot import module"), err


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out.strip()
    assert out == VERSION == f"navgame {navgame.__version__} (benchmark {provenance.BENCHMARK_VERSION})"
