"""The paper's figures by behaviour: Fig. 3's back-off and pass, Fig. 7's tracking; one style for every figure;
``navgame figures``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from matplotlib.text import Text

from navgame.cli import main
from navgame.game import scenarios
from navgame.viz import style
from navgame.viz.phi import measured_phi, plot_phi
from navgame.viz.render import Trajectory, record, snapshot_grid

MIN_BACK = 0.5
"""A backtrack: the robot's distance to the target's surface rises for at least this long (s)."""


def _backtracks(traj: Trajectory, until: float) -> list[float]:
    """Sustained rises (>= MIN_BACK s) of the robot's distance to the target's surface before ``until``."""
    return traj.backtracks(MIN_BACK, until=until)


# ----------------------------------------------------------------------------------------------- Fig. 3


@pytest.mark.parametrize("seed", [None, 0, 1, 2, 3])
def test_fig3_backs_off_then_passes_and_captures(seed: int | None) -> None:
    """On the nominal start (None) and jittered ones: the gap closes, the robot backs off at least once (its
    distance to the target rises for >= 0.5 s) before the capture, and passes between the obstacles."""
    sc = scenarios.make("fig3")
    assert sc.params.v_robot_max == pytest.approx(0.3) and sc.speed_ratio == pytest.approx(3.0)
    traj = record(sc.with_overrides(jitter=0.0) if seed is None else sc, seed=seed or 0)
    assert traj.outcome == "capture", traj.describe()
    t_cap = float(traj.t[-1])
    gap = np.linalg.norm(traj.obstacles[:, 0] - traj.obstacles[:, 1], axis=-1) - sum(sc.params.obstacle_radii)
    assert gap.min() < 3 * sc.params.separation  # the gap closes
    backs = _backtracks(traj, t_cap)
    assert len(backs) >= 1, traj.describe()
    up = np.flatnonzero((traj.robot[:-1, 1] < 0) & (traj.robot[1:, 1] >= 0))
    i = int(up[-1])
    lo, hi = sorted(traj.obstacles[i, :, 0])
    assert lo < traj.robot[i, 0] < hi  # through the gap, not around the obstacles


def test_fig3_nominal_backs_off_twice() -> None:
    traj = record("fig3", jitter=0.0)
    assert len(_backtracks(traj, float(traj.t[-1]))) >= 2  # "fails ... in two consecutive attempts"


# ----------------------------------------------------------------------------------------------- Fig. 7


@pytest.fixture(scope="module")
def lab() -> Trajectory:
    sc = scenarios.make("sphero_lab")
    assert sc.tracking
    return record(sc, capture_ends=False)


def test_sphero_lab_tracks_the_target(lab: Trajectory) -> None:
    p = lab.params
    assert lab.t[-1] == pytest.approx(60.0) and lab.outcome == "capture"
    assert lab.phi[0] >= 0.8
    assert np.any(lab.phi[lab.t < 8.0] < 0.05)
    assert np.isfinite(lab.capture_time) and lab.capture_time < 8.0
    late = lab.t >= 8.0
    surface = np.linalg.norm(lab.robot[late] - lab.target[late], axis=-1) - p.target_radius
    assert surface.max() <= 10.0  # cm: within the target's neighbourhood for the remaining 52 s
    assert np.all(lab.phi[late] < 0.05)


def test_measured_phi_is_noisy_and_deterministic(lab: Trajectory) -> None:
    m = measured_phi(lab, 2.0, seed=1)
    assert m.shape == lab.phi.shape and np.all((m >= 0) & (m <= 1))
    np.testing.assert_array_equal(m, measured_phi(lab, 2.0, seed=1))
    assert not np.allclose(m, lab.phi) and np.allclose(measured_phi(lab, 0.0), lab.phi)
    with pytest.raises(ValueError, match="noise"):
        measured_phi(lab, -1.0)


def test_cli_render_tracks_by_default(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "lab.png"
    assert main(["render", "sphero_lab", "--out", str(out), "--noise", "2", "--panels", "4"]) == 0
    text = capsys.readouterr().out
    assert "then tracking to t = 60.00" in text and (tmp_path / "lab_phi.pdf").exists()
    assert main(["render", "sphero_lab", "--out", str(out), "--no-track", "--no-phi"]) == 0
    text = capsys.readouterr().out
    assert "tracking" not in text and "capture at t = " in text
    assert main(["render", "fig4", "--out", str(out), "--track", "--steps", "5", "--no-phi"]) == 0


# ------------------------------------------------------------------------------------------------ style


def test_color_of_is_fixed_and_order_independent() -> None:
    config_a = ["static", "swarm:nu1=3,nu2=5", "chaser:gain=0.5", "mypkg.adv:Mine:x=1"]
    config_b = list(reversed(config_a))
    colors_a = {a: style.color_of("adversary", a) for a in config_a}
    colors_b = {a: style.color_of("adversary", a) for a in config_b}
    assert colors_a == colors_b
    # options make a variant of the family: another shade of the same hue (see test_every_distinct_spec_...)
    variants = [style.color_of("adversary", s) for s in ("swarm", "swarm:nu1=3", "swarm:nu1=9")]
    assert len(set(variants)) == 3 and len({round(_hue(c), 2) for c in variants}) == 1
    names = ["static", "oscillate", "circle", "random", "swarm", "blocker", "chaser", "ppo", "intercept", "cage",
             "cupguard", "leadcup", "hugguard", "wideguard", "widecup", "switch", "pocket", "shieldcup", "trap", "snare",
             "portfolio", "portfolio_snare"]  # fmt: skip
    assert set(names) == set(style.ADVERSARY_COLORS) == set(style.ADVERSARY_MARKERS)
    assert len({style.color_of("adversary", n) for n in names}) == len(names)
    assert style.TARGET_COLOR not in {style.color_of("adversary", n) for n in names}
    # learned adversaries: a colour per model file, whatever the folder or the options
    models = [f"ppo:training/models/redteam_{m}.zip" for m in ("k2", "k10", "k1000", "ppo")]
    assert len({style.color_of("adversary", m) for m in models}) == len(models)
    assert style.color_of("adversary", models[0]) == style.color_of(
        "adversary", "ppo:elsewhere/redteam_k2.zip"
    )
    assert (
        style.marker_of("adversary", "swarm") == "o"
    )  # a packaged name's fixed marker (its variants: hashed)
    ctrl = ["potential_field", "greedy", "orca", "ppo:runs/a.zip", "navfn:k=2", "navfn:k=10", "navfn:k=100"]
    assert len({style.color_of("controller", c) for c in ctrl}) == len(ctrl)
    assert style.color_of("controller", "navfn") == style.color_of("controller", "navfn:k=10")
    unknown = style.color_of("adversary", "mystery")
    assert unknown == style.color_of("adversary", "mystery") and unknown.startswith("#")
    assert round(_hue(unknown), 2) == round(_hue(style.color_of("adversary", "mystery:opt=1")), 2)
    with pytest.raises(ValueError, match="kind"):
        style.color_of("robotish", "x")


def _hue(color: str) -> float:
    import colorsys

    from matplotlib.colors import to_rgb

    return colorsys.rgb_to_hls(*to_rgb(color))[0]


def test_phi_label_tells_values_near_one_apart() -> None:
    labels = {style.phi_label(v) for v in (1 - 1e-7, 1 - 1e-5, 1 - 3e-4, 0.995)}
    assert len(labels) == 4 and not any("1.000" in s for s in labels)
    assert style.phi_label(0.4123) == r"$\varphi$ = 0.412"


def _capture_figures(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    figs: list[Any] = []
    real = style.save

    def save(fig: Any, path: Any, **kw: Any) -> list[Path]:
        figs.append(fig)
        return real(fig, path, **kw)

    monkeypatch.setattr(style, "save", save)
    return figs


def _font_sizes(fig: Any) -> list[float]:
    return [t.get_fontsize() for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]


def test_figures_fonts_units_and_pdf(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from navgame.certify import certify
    from navgame.core.world import SphereWorld
    from navgame.viz.certificate import plot_certificate

    figs = _capture_figures(monkeypatch)
    traj = record("fig4", max_steps=20)
    snapshot_grid(traj, None, tmp_path / "grid.png", n=8)
    plot_phi(traj, tmp_path / "phi.png")
    lab = record("sphero_lab", max_steps=10)
    snapshot_grid(lab, None, tmp_path / "lab.png", n=2)
    world = SphereWorld(1.0, np.array([[0.4, 0.0]]), np.array([0.2]), np.array([0.0, 0.5]), 0.1)
    plot_certificate(certify(world, empirical=False, n_delta=50), 10.0, tmp_path / "cert.png", grid=40)
    assert len(figs) == 4
    for fig in figs:
        sizes = _font_sizes(fig)
        assert sizes and min(sizes) >= style.MIN_FONT_PT
        assert fig.get_figwidth() <= style.FULL_WIDTH + 1e-9  # drawn at print size
        for ax in fig.axes:
            if ax.get_visible() and ax.axison:
                cols = [a.get_subplotspec().colspan.start for a in fig.axes if a.get_subplotspec()]
                assert max(cols, default=0) < style.MAX_COLUMNS
    texts = [t.get_text() for fig in figs for t in fig.findobj(Text)]
    assert "x [cm]" in texts and "t [s]" in texts and r"$x\,/\,\rho_0$" in texts
    for stem in ("grid", "phi", "lab", "cert"):
        assert (tmp_path / f"{stem}.png").exists()
        assert (tmp_path / f"{stem}.pdf").read_bytes()[:4] == b"%PDF"
    # a blocked-looking run (phi near 1 throughout) still shows different values in every panel
    grid_titles = [t.get_text() for t in figs[0].findobj(Text) if t.get_text().startswith("(")]
    assert len(grid_titles) == 8 and not any("1.000" in t for t in grid_titles)


def test_obstacles_take_their_adversarys_colour(tmp_path: Path) -> None:
    from matplotlib.colors import to_hex
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    from navgame.viz.world import draw_world

    traj = record("fig4", max_steps=2)
    fig = Figure()
    ax = fig.add_subplot(1, 1, 1)
    draw_world(ax, traj.frame(0), traj.params, adversary="swarm:nu1=3")
    faces = {to_hex(p.get_facecolor(), keep_alpha=False) for p in ax.patches if isinstance(p, Circle)}
    assert style.color_of("adversary", "swarm:nu1=3") in faces and style.TARGET_COLOR in faces


# ------------------------------------------------------------------------------------------ navgame figures


def test_navgame_figures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from navgame.cli import figures
    from navgame.viz import bench_plots

    monkeypatch.setattr(figures, "PAPER", (("fig4", "fig4", {"nominal": True, "jitter": 0.0}),))
    calls: list[tuple[Any, ...]] = []

    def fake(out: Path, summary: Any, thresholds: Any, robust: Any = None) -> list[Path]:
        calls.append((out, len(summary), robust is not None))
        (out / "capture_vs_ratio.png").write_bytes(b"png")
        return [out / "capture_vs_ratio.png"]

    monkeypatch.setattr(bench_plots, "draw_bench_plots", fake)
    bench = tmp_path / "bench"
    bench.mkdir()
    (bench / "summary.csv").write_text("scenario,controller,adversary,speed_ratio\nfig4,navfn,swarm,3\n")
    (bench / "thresholds.csv").write_text("scenario\n")
    out = tmp_path / "docs"
    assert main(["figures", "--out", str(out), "--bench", str(bench)]) == 0
    text = capsys.readouterr().out
    for name in ("fig4.png", "fig4.pdf", "fig4_phi.png", "phi_fig4.png", "phi_fig4.pdf"):
        assert (out / name).exists() and f"wrote {out / name}" in text
    assert calls == [(out / "bench_bench", 1, False)]
    assert main(["figures", "--out", str(out), "--bench", str(tmp_path / "nope")]) == 2


def test_bench_plots_colour_an_adversary_the_same_whatever_its_position(tmp_path: Path) -> None:
    """Two suites listing the same adversaries in different orders draw each one in the same colour."""
    from matplotlib.colors import to_hex

    from navgame.viz import bench_plots

    def summary(advs: list[str]) -> list[dict[str, str]]:
        return [{"scenario": "swarm4", "controller": "navfn:k=10", "adversary": a, "speed_ratio": str(r),
                 "capture_rate": "0.5", "capture_lo": "0.4", "capture_hi": "0.6", "collision_rate": "0",
                 "timeout_rate": "0.5"} for a in advs for r in (1.0, 2.0)]  # fmt: skip

    colours = []
    for advs in (["swarm", "cage", "intercept"], ["intercept", "swarm", "cage"]):
        captured: dict[str, str] = {}
        import matplotlib.axes

        orig = matplotlib.axes.Axes.plot

        def spy(self, *args, captured=captured, orig=orig, **kw):  # type: ignore[no-untyped-def]
            if "label" in kw and "color" in kw:
                captured[kw["label"]] = to_hex(kw["color"])
            return orig(self, *args, **kw)

        matplotlib.axes.Axes.plot = spy  # type: ignore[method-assign]
        try:
            bench_plots.grid_plot(summary(advs), None, "capture", "capture rate", tmp_path / "c.png")
        finally:
            matplotlib.axes.Axes.plot = orig  # type: ignore[method-assign]
        colours.append(captured)
    assert colours[0] == colours[1] and len(set(colours[0].values())) == 3


def _bench_tables(
    controllers: list[str], adversaries: list[str], scenarios: list[str]
) -> tuple[list[dict[str, str]], list[dict[str, str]], list[dict[str, str]]]:
    """Synthetic ``summary.csv`` / ``thresholds.csv`` / ``robust.csv`` rows: capture rising with the ratio."""
    ratios = [0.5, 1.0, 2.0, 4.0, 8.0]
    summary, thresholds, robust = [], [], []
    for s in scenarios:
        for ci, c in enumerate(controllers):
            for ai, a in enumerate(adversaries):
                mid = 1.0 + 0.5 * ai + 0.3 * ci
                for r in ratios:
                    cap = 1 / (1 + (mid / r) ** 3)
                    coll = 0.5 * (1 - cap) if r < 1 else 0.0
                    summary.append({"scenario": s, "controller": c, "adversary": a, "speed_ratio": repr(r),
                                    "episodes": "20", "collisions": repr(20 * coll), "capture_rate": repr(cap),
                                    "capture_lo": repr(max(cap - 0.1, 0)), "capture_hi": repr(min(cap + 0.1, 1)),
                                    "collision_rate": repr(coll), "collision_lo": "0", "collision_hi": repr(coll),
                                    "timeout_rate": repr(1 - cap - coll)})  # fmt: skip
                thresholds.append(
                    {
                        "scenario": s,
                        "controller": c,
                        "adversary": a,
                        "status": "crossed",
                        "threshold": repr(mid),
                        "ci_low": repr(mid / 1.2),
                        "ci_high": repr(mid * 1.2),
                    }
                )
            worst = len(adversaries) - 1
            status = "never captures" if ci == len(controllers) - 1 else "crossed"
            mid = 1.0 + 0.5 * worst + 0.3 * ci
            robust.append({"controller": c, "scenario": s, "status": status,
                           "threshold": "nan" if status != "crossed" else repr(mid),
                           "ci_low": "8.0" if status != "crossed" else repr(mid / 1.2),
                           "ci_high": "inf" if status != "crossed" else repr(mid * 1.2),
                           "adversary": adversaries[worst], "adversaries": str(len(adversaries)),
                           "method": "grid"})  # fmt: skip
    return summary, thresholds, robust


@pytest.mark.slow
def test_bench_plots_follow_the_style(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every benchmark figure: PNG + PDF, at most 7 in wide with fonts >= 8 pt, at most 4 panel columns (6
    controllers), the legend outside every axes, each adversary's lines in its fixed colour; the robust
    threshold names its adversary in that colour."""
    from matplotlib.colors import to_hex
    from matplotlib.lines import Line2D

    from navgame.viz import bench_plots

    figs = _capture_figures(monkeypatch)
    ctrl = ["navfn:k=2", "navfn:k=10", "navfn:k=100", "potential_field", "greedy", "ppo:runs/robot.zip"]
    advs = ["static", "swarm:nu1=3,nu2=5", "cage", "intercept"]
    summary, thresholds, robust = _bench_tables(ctrl, advs, ["swarm4", "fig4"])
    paths = bench_plots.draw_bench_plots(tmp_path, summary, thresholds, robust)
    for stem in bench_plots.PLOTS:
        assert (tmp_path / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", stem
        assert (tmp_path / f"{stem}.pdf").read_bytes()[:4] == b"%PDF", stem
        assert tmp_path / f"{stem}.png" in paths and tmp_path / f"{stem}.pdf" in paths
    assert len(figs) == len(bench_plots.PLOTS)
    for fig in figs:
        sizes = _font_sizes(fig)
        assert sizes and min(sizes) >= style.MIN_FONT_PT
        assert fig.get_figwidth() <= style.FULL_WIDTH + 1e-9
        panels = [a for a in fig.axes if a.get_visible() and a.get_subplotspec() is not None]
        assert max(a.get_subplotspec().colspan.stop for a in panels) <= style.MAX_COLUMNS
        renderer = fig.canvas.get_renderer()
        for legend in fig.legends:
            box = legend.get_window_extent(renderer)
            assert not any(box.overlaps(a.get_window_extent(renderer)) for a in panels)
        for ax in panels:
            assert ax.get_legend() is None  # never on the data
    capture = figs[0]
    lines = [ln for ax in capture.axes for ln in ax.get_lines() if ln.get_label() in advs]
    assert lines and all(
        to_hex(ln.get_color()) == style.color_of("adversary", str(ln.get_label())) for ln in lines
    )
    robust_fig = figs[bench_plots.PLOTS.index("robust_threshold")]
    named = [t for t in robust_fig.findobj(Text) if t.get_text().endswith(" intercept")]
    assert len(named) == 2 * len(ctrl)  # every robot in both scenarios, the worst adversary named
    assert all(to_hex(t.get_color()) == style.color_of("adversary", "intercept") for t in named)
    assert any(t.get_text().startswith("> 8") for t in named)  # never captures: beyond the range
    edges = [ln for ax in robust_fig.axes for ln in ax.get_lines() if isinstance(ln, Line2D)
             and ln.get_marker() == ">"]  # fmt: skip
    assert len(edges) >= 2


def test_panel_layout_has_at_most_four_columns() -> None:
    from navgame.viz.bench_plots import panel_layout

    c6 = [f"c{i}" for i in range(6)]
    assert panel_layout(["a", "b"], c6)[:2] == (6, 2) and panel_layout(["a", "b"], c6)[3] == "controller rows"
    assert panel_layout(["a", "b"], c6[:4])[:2] == (2, 4)
    rows, cols, pos, mode = panel_layout(["a"], c6)
    assert (rows, cols, mode) == (2, 3, "wrapped") and pos[("a", "c5")] == (1, 2)
    rows, cols, pos, mode = panel_layout([f"s{i}" for i in range(5)], c6)
    assert cols == 4 and rows == 8 and len(set(pos.values())) == 30


def test_robust_plot_needs_rows(tmp_path: Path) -> None:
    from navgame.viz.bench_plots import draw_bench_plots, robust_plot

    assert robust_plot([], (0.5, 8.0), tmp_path / "r.png") == []
    summary, thresholds, robust = _bench_tables(["navfn:k=10", "greedy"], ["static", "cage"], ["swarm4"])
    draw_bench_plots(tmp_path, summary, thresholds, robust)
    assert (tmp_path / "robust_threshold.png").exists() and not (tmp_path / "threshold_vs_k.png").exists()
    draw_bench_plots(tmp_path, summary, thresholds, None)  # a stale robust figure is removed
    assert (
        not (tmp_path / "robust_threshold.png").exists() and not (tmp_path / "robust_threshold.pdf").exists()
    )


def test_plot_labels_tell_training_seeds_apart_and_keep_options() -> None:
    """Five seeds of one run (``.../seed-N/model.zip``) get five labels; a filtered model keeps its options."""
    from navgame.viz.bench_plots import label_of

    labels = {label_of(f"ppo:runs/robot_multi/seed-{s}/model.zip") for s in range(5)}
    assert labels == {f"ppo:seed-{s}/model" for s in range(5)}
    assert (
        label_of("nfsafe:ppo:baselines/models/ppo_robot_multi.zip,layer=0.1")
        == "nfsafe:ppo:ppo_robot_multi,layer=0.1"
    )
    assert label_of("ppo:training/models/resid_k10.zip") == "ppo:resid_k10"
    assert label_of("navfn:k=2") == "navfn:k=2"


# ------------------------------------------------------------------------------------- identity of specs

MODELS = ["ppo:runs/a/seed-0/model.zip", "ppo:runs/b/seed-0/model.zip", "ppo:runs/a/seed-1/model.zip"]


def test_every_distinct_spec_gets_its_own_colour_and_marker_pair() -> None:
    specs = ["trap", "trap:k=2", "trap:k=3", "swarm", "swarm:nu1=3,nu2=5", *MODELS, "chaser:Chaser",
             "chaser:Chaser:gain=0.5", *(f"mystery:x={i}" for i in range(150))]  # fmt: skip
    ids = style.identities("adversary", specs)
    assert set(ids) == set(specs) and len(set(ids.values())) == len(
        specs
    )  # 150 variants: collisions resolved
    assert ids == style.identities("adversary", list(reversed(specs)))  # order does not matter
    assert ids["trap"] != ids["trap:k=2"]
    assert ids["trap"] == (style.ADVERSARY_COLORS["trap"], style.ADVERSARY_MARKERS["trap"])  # bare: the table
    assert len({ids[m] for m in MODELS}) == 3
    # stable: the same spec, the same pair, in another process (no hash() of str, which is salted)
    code = f"from navgame.viz import style; print([style.identities(k, {specs[:8]!r}) for k in ('adversary', 'controller')])"
    env = {**os.environ, "PYTHONHASHSEED": "123"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == repr([style.identities(k, specs[:8]) for k in ("adversary", "controller")])
    ctrl = style.identities(
        "controller", ["navfn:k=10", "navfn:k=10,c=2", "nfsafe:ppo:a.zip", "nfsafe:ppo:b.zip"]
    )
    assert len(set(ctrl.values())) == 4


def test_labels_keep_options_and_tell_two_models_apart() -> None:
    labels = style.labels_of(["trap", "trap:k=2", *MODELS, "nfsafe:ppo:models/x.zip,layer=0.1"])
    assert labels["trap"] == "trap" and labels["trap:k=2"] == "trap:k=2"
    assert labels["ppo:runs/a/seed-0/model.zip"] == "ppo:a/seed-0/model"
    assert labels["ppo:runs/b/seed-0/model.zip"] == "ppo:b/seed-0/model"
    assert labels["ppo:runs/a/seed-1/model.zip"] == "ppo:seed-1/model"  # unique already: short
    assert labels["nfsafe:ppo:models/x.zip,layer=0.1"] == "nfsafe:ppo:x,layer=0.1"
    assert len(set(labels.values())) == len(labels)
    same_stem = style.labels_of(["ppo:one/a.zip", "ppo:two/a.zip"])
    assert same_stem == {"ppo:one/a.zip": "ppo:one/a", "ppo:two/a.zip": "ppo:two/a"}


def test_bench_figures_draw_variants_and_models_apart_and_alike_across_figures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from matplotlib.colors import to_hex

    from navgame.viz import bench_plots

    figs = _capture_figures(monkeypatch)
    advs = ["trap", "trap:k=2", *MODELS[:2]]
    summary, thresholds, robust = _bench_tables(["navfn:k=10", "greedy"], advs, ["fig4"])
    bench_plots.draw_bench_plots(tmp_path, summary, thresholds, robust)
    capture = figs[bench_plots.PLOTS.index("capture_vs_ratio")]
    drawn = {ln.get_label(): (to_hex(ln.get_color()), ln.get_marker()) for ax in capture.axes
             for ln in ax.get_lines() if ln.get_label() in advs}  # fmt: skip
    assert set(drawn) == set(advs) and len(set(drawn.values())) == len(advs)
    legend = {t.get_text() for leg in capture.legends for t in leg.get_texts()}
    assert {"trap", "trap:k=2", "ppo:a/seed-0/model", "ppo:b/seed-0/model"} <= legend
    # the robust figure names the worst adversary (a model) in the colour its line has in the capture figure
    worst = MODELS[1]
    named = [t for t in figs[bench_plots.PLOTS.index("robust_threshold")].findobj(Text)
             if t.get_text().endswith("ppo:b/seed-0/model")]  # fmt: skip
    assert named and all(to_hex(t.get_color()) == drawn[worst][0] for t in named)


def test_help_imports_neither_the_figures_nor_matplotlib() -> None:
    code = (
        "import sys\nfrom navgame.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in sys.modules if m.startswith(('navgame.viz', 'matplotlib'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"
