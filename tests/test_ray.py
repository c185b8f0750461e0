"""The Ray backend: a local Ray with 2 CPUs gives the local backend's tables row for row, and a worker
killed mid-sweep loses nothing (its task is retried; finished chunks stay on the driver's disk)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from navgame.bench.config import parse_config
from navgame.bench.sweep import run_sweep

ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install -e '.[ray]')")

TINY: dict[str, Any] = {
    "name": "tiny-ray",
    "controllers": ["navfn:k=10"],
    "adversaries": ["swarm:nu1=3,nu2=5", "random"],
    "scenarios": ["fig4"],
    "speed_ratios": [1.0, 3.0],
    "episodes": 8,
    "seed": 5,
    "chunk_size": 4,
    "bootstrap": 40,
    "overrides": {"horizon": 60},
}


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    flag = tmp_path_factory.mktemp("ray") / "killed-once"
    os.environ["NAVGAME_TEST_KILL_WORKER_ONCE"] = str(flag)
    from navgame.bench import ray_backend

    ray_backend.init(None, 2)
    yield flag
    ray.shutdown()
    os.environ.pop("NAVGAME_TEST_KILL_WORKER_ONCE", None)


def _tables(d: Path) -> dict[str, str]:
    return {f: (d / f).read_text() for f in ("episodes.csv", "summary.csv", "thresholds.csv")}


def test_ray_backend_matches_local_and_survives_a_killed_worker(local_ray: Path, tmp_path: Path) -> None:
    cfg = parse_config(dict(TINY), name="tiny-ray")
    run_sweep(cfg, tmp_path / "local", jobs=1, progress=False)
    meta = run_sweep(cfg, tmp_path / "ray", progress=False, backend="ray")
    assert local_ray.exists(), "the test hook should have killed one worker"
    assert _tables(tmp_path / "ray") == _tables(tmp_path / "local")
    assert meta["invocations"][-1]["backend"].startswith("ray")
    assert len(list((tmp_path / "ray" / "chunks").glob("*.csv"))) == 8


def test_ray_sweep_resumes_after_the_driver_stops(local_ray: Path, tmp_path: Path) -> None:
    cfg = parse_config(dict(TINY), name="tiny-ray")
    run_sweep(cfg, tmp_path / "local", jobs=1, progress=False)

    class Stop(Exception):
        pass

    def stop_after(n: int) -> None:
        if n == 3:
            raise Stop

    with pytest.raises(Stop):
        run_sweep(cfg, tmp_path / "ray", progress=False, backend="ray", after_chunk=stop_after)
    kept = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "ray" / "chunks").glob("*.csv")}
    assert len(kept) == 3
    meta = run_sweep(cfg, tmp_path / "ray", progress=False, backend="ray")
    assert meta["invocations"][-1]["episodes_reused"] == 12
    for name, mtime in kept.items():  # finished chunks were not recomputed
        assert (tmp_path / "ray" / "chunks" / name).stat().st_mtime_ns == mtime
    assert _tables(tmp_path / "ray") == _tables(tmp_path / "local")


def test_train_adversary_seeds_on_ray(local_ray: Path, tmp_path: Path) -> None:
    from navgame.cli import main

    repo = Path(__file__).resolve().parents[1]
    config = str(repo / "training/configs/tiny.toml")
    args = ["--config", config, "--out", str(tmp_path), "--seeds", "0-1", "--backend", "ray", "--no-progress"]
    rc = main(["train-adversary", *args])
    assert rc == 0
    for s in (0, 1):
        run = tmp_path / f"seed-{s}"
        assert (run / "model.zip").exists() and (run / "config.json").exists()
        assert any((run / "checkpoints").glob("*.zip"))
    c0 = (tmp_path / "seed-0" / "config.json").read_text()
    c1 = (tmp_path / "seed-1" / "config.json").read_text()
    assert c0 != c1
