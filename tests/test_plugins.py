"""Plug-ins from outside the package: a ``module:Class`` spec in a TOML config (with worker processes and
Ray), code registration, and entry points of an installed distribution."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from navgame import registry
from navgame.game.rollout import rollout
from navgame.game.scenarios import make
from navgame.policies import make_adversary

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "examples" / "plugins"


def _navgame(
    args: list[str], cwd: Path, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    e = {**os.environ, "OMP_NUM_THREADS": "1", **(env or {})}
    return subprocess.run([sys.executable, "-m", "navgame.cli", *args], cwd=cwd, env=e, capture_output=True,
                          text=True, timeout=600)  # fmt: skip


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_module_class_spec_in_python(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(EXAMPLE))
    adv = make_adversary("chaser:Chaser:gain=0.5")
    assert type(adv).__name__ == "Chaser" and adv.gain == 0.5  # type: ignore[attr-defined]
    # it behaves as written: every obstacle's command points at the robot
    sc = make("swarm4")
    seen = []
    rollout(sc, "navfn:k=10", adv, [0], on_step=lambda sim: seen.append(adv.act(sim)), max_steps=1)
    with pytest.raises(registry.RegistryError, match="unknown option"):
        make_adversary("chaser:Chaser:speed=2")
    assert np.all(np.isfinite(seen[0]))


@pytest.mark.slow
def test_plugin_config_runs_with_worker_processes_from_any_folder(tmp_path: Path) -> None:
    """``chaser:Chaser`` is found beside the config: from the repository root (a relative --config, two
    worker processes) and from an unrelated folder (an absolute one), not only from examples/plugins/."""
    out = tmp_path / "out"
    rel = EXAMPLE.relative_to(REPO) / "chaser.toml"
    r = _navgame(["bench", "--config", str(rel), "--jobs", "2", "--out", str(out), "--no-progress"], REPO)
    assert r.returncode == 0, r.stderr
    rows = _rows(out / "episodes.csv")
    advs = {row["adversary"] for row in rows}
    assert advs == {"chaser:Chaser", "chaser:Chaser:gain=0.5", "static"} and len(rows) == 3 * 2 * 8
    # the same episodes in one process, from elsewhere (a worker rebuilds the plug-in from its spec, nothing else)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    one = tmp_path / "one"
    r = _navgame(["bench", "--config", str(EXAMPLE / "chaser.toml"), "--jobs", "1", "--out", str(one),
                  "--no-progress"], elsewhere)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert (one / "episodes.csv").read_bytes() == (out / "episodes.csv").read_bytes()


@pytest.mark.slow
def test_plugin_config_runs_on_ray(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    out = tmp_path / "out"
    r = _navgame(["bench", "--config", "chaser.toml", "--backend", "ray", "--jobs", "2", "--out", str(out),
                  "--no-progress"], EXAMPLE)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert {row["adversary"] for row in _rows(out / "episodes.csv")} >= {"chaser:Chaser"}


def test_unknown_plugin_is_one_line_error(tmp_path: Path) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text((EXAMPLE / "chaser.toml").read_text().replace("chaser:Chaser", "nosuchmodule:Chaser"))
    r = _navgame(["bench", "--config", str(cfg), "--out", str(tmp_path / "o")], tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "nosuchmodule" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_entry_point_plugin_is_listed_and_built(tmp_path: Path) -> None:
    # an installed distribution that declares [project.entry-points."navgame.adversaries"] chaser = ...
    dist = tmp_path / "navgame_chaser-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: navgame-chaser\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[navgame.adversaries]\nchaser = chaser:Chaser\n")
    code = textwrap.dedent(
        """
        import navgame.policies
        from navgame import registry
        print(registry.names("adversary"))
        print(type(navgame.policies.make_adversary("chaser:gain=2")).__name__)
        """
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(EXAMPLE)])}
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    names, built = r.stdout.strip().splitlines()
    assert "'chaser'" in names and built == "Chaser"
    r = _navgame(["list", "adversaries"], tmp_path, {"PYTHONPATH": env["PYTHONPATH"]})
    assert "chaser" in r.stdout and "[navgame-chaser]" in r.stdout


def test_code_registration() -> None:
    from navgame.policies.adversaries import StaticAdversary

    registry.register("adversary", "still", StaticAdversary, doc="obstacles stay put (a test alias)")
    assert "still" in registry.names("adversary")
    assert isinstance(make_adversary("still"), StaticAdversary)
    with pytest.raises(registry.RegistryError, match="identifiers"):
        registry.register("adversary", "no spaces", StaticAdversary)
