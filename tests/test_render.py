"""Rendering: files of the right size, the ``navgame render`` command, errors."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from navgame.cli import main
from navgame.game import scenarios
from navgame.viz.phi import plot_phi
from navgame.viz.render import animate, record, snapshot_grid
from navgame.viz.world import Frame, draw_world


@pytest.fixture(scope="module")
def traj():  # type: ignore[no-untyped-def]
    return record("fig4", seed=0, max_steps=25)


def _image(path: Path) -> Image.Image:
    assert path.exists() and path.stat().st_size > 1000, path
    return Image.open(path)


def test_rollout_records_every_step(traj) -> None:  # type: ignore[no-untyped-def]
    p = traj.params
    assert traj.steps == 25 and traj.outcome == "running"
    assert traj.robot.shape == (26, p.n) and traj.obstacles.shape == (26, p.m, p.n)
    assert traj.target.shape == (26, p.n) and traj.phi.shape == (26,)
    assert np.all(np.diff(traj.t) > 0) and np.all((traj.phi >= 0) & (traj.phi <= 1))
    full = record("fig4", seed=0)
    assert full.outcome in ("capture", "collision", "timeout") and full.steps <= p.horizon
    np.testing.assert_array_equal(full.robot[:26], traj.robot)  # same seed, same episode


def test_snapshot_grid_and_phi_png(traj, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    im = _image(snapshot_grid(traj, traj.params, tmp_path / "grid.png", n=8, contours_k=10.0))
    assert im.format == "PNG" and im.size == (1400, 824)  # 7 in (full width) at 200 dpi
    assert (tmp_path / "grid.pdf").read_bytes()[:4] == b"%PDF"
    im = _image(snapshot_grid(traj, None, tmp_path / "three.png", n=3))
    assert im.size == (1050, 474)
    im = _image(snapshot_grid(traj, None, tmp_path / "twelve.png", n=12))
    assert im.size == (1400, 3 * 350 + 124)  # at most 4 columns
    im = _image(plot_phi(traj, tmp_path / "phi.png"))
    assert im.format == "PNG" and im.size == (1400, 580) and (tmp_path / "phi.pdf").exists()


def test_animate_gif(traj, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    im = _image(animate(traj, traj.params, tmp_path / "a.gif", max_frames=10))
    assert im.format == "GIF" and im.size == (640, 640) and getattr(im, "n_frames", 1) >= 5
    with pytest.raises(ValueError, match=".gif or .mp4"):
        animate(traj, traj.params, tmp_path / "a.avi")


def test_draw_world_accepts_states_and_3d() -> None:
    sc = scenarios.make("random", n=3, m=3)
    sim = sc.make_sim()
    sim.reset([0, 1], *sc.sample_start([0, 1]))
    fig = Figure()
    ax = fig.add_subplot(1, 1, 1)
    draw_world(ax, sim.state, sc.params, b=1, contours_k=5.0, legend=True)
    assert len(ax.patches) == 1 + sc.params.m + 1  # workspace, obstacles, target
    s = sim.state
    ax.clear()
    draw_world(ax, {"robot": s.robot[0], "obstacles": s.obstacles[0], "target": s.target[0]}, sc.params)
    ax.clear()
    draw_world(ax, Frame(s.robot[0], s.obstacles[0], s.target[0]), sc.params, trails={"robot": s.robot})


def test_cli_render(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fig3.png"
    gif = tmp_path / "fig3.gif"
    rc = main(["render", "fig3", "--out", str(out), "--gif", str(gif), "--steps", "20", "--seed", "1",
               "--contours", "--speed-ratio", "2.5"])  # fmt: skip
    assert rc == 0
    text = capsys.readouterr().out
    phi = tmp_path / "fig3_phi.png"
    for f in (out, phi, gif):
        assert f"wrote {f}" in text
        _image(f)
    for f in (out.with_suffix(".pdf"), phi.with_suffix(".pdf")):
        assert f"wrote {f}" in text and f.exists()
    assert "fig3 seed 1" in text and "still running" in text
    assert _image(out).size == (1400, 824)
    rc = main(["render", "fig4", "--out", str(tmp_path / "x.png"), "--phi", str(tmp_path / "p.png"),
               "--adversary", "static", "--steps", "5", "--panels", "4"])  # fmt: skip
    assert rc == 0 and _image(tmp_path / "p.png").size == (1400, 580)
    assert _image(tmp_path / "x.png").size == (1400, 474)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["render", "nosuch"], "unknown scenario 'nosuch'"),
        (["render", "fig4", "--adversary", "dance"], "unknown adversary 'dance'"),
        (["render", "fig4", "--out", "grid.jpg"], ".png"),
        (["render", "fig4", "--steps", "0"], "--steps"),
        (["render", "fig4", "--noise", "-1"], "--noise"),
    ],
)
def test_cli_errors(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [a if a != "grid.jpg" else str(tmp_path / a) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "navgame render: error:" in err and message in err
    assert not list(tmp_path.iterdir())


def _no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make any rollout of ``navgame render`` fail loudly: the errors below must come before it."""
    import navgame.viz.render as viz_render

    def simulated(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("navgame render simulated before checking its outputs")

    monkeypatch.setattr(viz_render, "record", simulated)


def test_cli_render_creates_missing_output_folders(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "new" / "deeper" / "fig4.png"
    gif = tmp_path / "anim" / "fig4.gif"
    assert main(["render", "fig4", "--out", str(out), "--gif", str(gif), "--steps", "3"]) == 0
    text = capsys.readouterr().out
    for f in (out, out.with_name("fig4_phi.png"), gif):
        assert f.stat().st_size > 0 and f"wrote {f}" in text


def test_cli_render_without_ffmpeg_fails_before_simulating(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    _no_simulation(monkeypatch)
    empty = tmp_path / "bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))  # no ffmpeg anywhere
    out = tmp_path / "o"
    assert main(["render", "fig4", "--out", str(out / "a.png"), "--gif", str(out / "a.mp4")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "navgame render: error:" in err[0]
    assert "ffmpeg" in err[0] and ".gif" in err[0] and "a.mp4" in err[0]
    assert not out.exists()  # nothing created


@pytest.mark.parametrize(
    ("option", "message"),
    [
        ("--gif", "an animation is a .gif or an .mp4 file"),
        ("--out", "cannot write there"),
        ("--phi", "cannot write there"),
    ],  # fmt: skip
)
def test_cli_render_bad_output_paths_fail_before_simulating(
    option: str,
    message: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    _no_simulation(monkeypatch)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    bad = {
        "--gif": str(tmp_path / "anim.avi"),
        "--out": str(blocker / "x.png"),
        "--phi": str(blocker / "p.png"),
    }
    argv = ["render", "fig4", option, bad[option]]
    if option != "--out":
        argv += ["--out", str(tmp_path / "grid.png")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and option in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
