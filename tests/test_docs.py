"""The README stays a short front page: at most 200 lines, its test command the one CI runs, its relative links
and images pointing at files that exist, and the headline's red-team table markers in place (the rest of the
documentation is the site built from docs/ by mkdocs.yml, checked by ``mkdocs build --strict`` in .ci/run)."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CI = ROOT / ".ci" / "run"

START = "<!-- redteam-table:start -->"
END = "<!-- redteam-table:end -->"

# [text](target) and ![alt](target), the target up to whitespace or ")" (an optional "title" after it)
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^```.*?^```", re.DOTALL | re.MULTILINE)


def readme() -> str:
    return README.read_text(encoding="utf-8")


def section(text: str, heading: str) -> str:
    """The body of the ``## heading...`` section, up to the next ``## `` heading."""
    match = re.search(rf"^## {re.escape(heading)}.*?$(.*?)(?=^## |\Z)", text, re.DOTALL | re.MULTILINE)
    assert match, f"README has no '## {heading}' section"
    return match.group(1)


def readme_test_command() -> str:
    """The README's test command: the bash block after "Run the tests" in the set-up section."""
    setup = section(readme(), "Set-up: two commands")
    match = re.search(r"Run the tests.*?```bash\n(.*?)\n```", setup, re.DOTALL)
    assert match, "the set-up section has no 'Run the tests' bash block"
    lines = [line for line in match.group(1).splitlines() if line.strip()]
    assert len(lines) == 1, f"the test command is one line, got {lines}"
    return lines[0].strip()


def ci_lines() -> list[str]:
    return [line.strip() for line in CI.read_text(encoding="utf-8").splitlines()]


FAIL = " || exit 1"
"""What ends CI's test line: set -e does not stop at a failure inside an && list."""


def ci_test_line() -> str:
    """The line of .ci/run under its "# The README's test command:" comment."""
    lines = ci_lines()
    marker = "# The README's test command:"
    assert marker in lines, f".ci/run has no {marker!r} line"
    return lines[lines.index(marker) + 1]


def ci_test_command() -> str:
    """CI's test line without its ``|| exit 1``, which it must have (a failing check must fail CI)."""
    line = ci_test_line()
    assert line.endswith(FAIL), f".ci/run's test line must end with {FAIL!r} (set -e ignores && lists)"
    return line[: -len(FAIL)]


def test_readme_is_at_most_200_lines() -> None:
    n = len(readme().splitlines())
    assert n <= 200, f"README.md has {n} lines; move the rest to docs/"


def test_readme_test_command_is_what_ci_runs() -> None:
    readme_cmd = readme_test_command()
    ci_cmd = ci_test_command()
    # The README's command is self-contained for a fresh machine: it makes and activates the venv first,
    # which .ci/run does on lines of its own before running the rest verbatim.
    prefix = "python3 -m venv .venv && . .venv/bin/activate && "
    assert readme_cmd.startswith(prefix), readme_cmd
    assert readme_cmd[len(prefix) :] == ci_cmd
    lines = ci_lines()
    assert "python3 -m venv .venv" in lines
    assert ". .venv/bin/activate" in lines
    assert lines.index(". .venv/bin/activate") < lines.index(ci_test_line())


def test_ci_builds_the_docs_after_the_tests() -> None:
    lines = ci_lines()
    docs = [line for line in lines if "mkdocs build --strict" in line]
    assert len(docs) == 1, docs
    assert lines.index(docs[0]) > lines.index(ci_test_line())
    assert (ROOT / "mkdocs.yml").is_file()


def test_readme_relative_links_and_images_exist() -> None:
    text = FENCE.sub("", readme())
    targets = LINK.findall(text)
    assert targets, "README.md has no links"
    missing = []
    for target in targets:
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # a URL (https:, mailto:) or an anchor in the README itself
        path = unquote(target.split("#", 1)[0])
        if not (README.parent / path).exists():
            missing.append(target)
    assert not missing, f"README.md links to files that do not exist: {missing}"


def test_readme_links_the_docs_pages() -> None:
    targets = set(LINK.findall(readme()))
    for page in ("docs/benchmark.md", "docs/red-team.md", "docs/robots.md", "docs/environments.md"):
        assert page in targets, f"README.md does not link {page}"


def test_redteam_table_markers_in_order() -> None:
    lines = [line.strip() for line in readme().splitlines()]
    assert lines.count(START) == 1 and lines.count(END) == 1, "one start and one end marker each"
    start, end = lines.index(START), lines.index(END)
    assert start < end
    headline = section(readme(), "Headline: the red team")
    assert START in headline and END in headline, "the markers are in the '## Headline: the red team' section"


def test_readme_headline_table_is_the_committed_red_team_results():
    """The README's red-team table is exactly what ``results/redteam`` gives (``python -m navgame.bench.headline
    results/redteam README.md`` writes it): no number in the headline without the run behind it."""
    from navgame.bench.headline import headline_table, replace_block

    results = ROOT / "results" / "redteam"
    assert (results / "robust.csv").is_file(), "results/redteam is the committed red-team run"
    assert replace_block(readme(), headline_table(results)) == readme(), (
        "README's red-team table differs from results/redteam: run python -m navgame.bench.headline "
        "results/redteam README.md"
    )


def test_readme_learned_red_team_table_is_the_committed_results():
    """The README's learned-vs-search table is what ``results/redteam_joint`` gives (``python -m
    navgame.bench.headline results/redteam_joint README.md --compare portfolio_snare
    ppo:training/models/redteam_joint.zip`` writes it: the distilled-then-RL model), and that run played
    the shipped models (it and its distilled init)."""
    import json

    from navgame.bench.chunks import spec_digests
    from navgame.bench.headline import JOINT, comparison_table, replace_block

    results = ROOT / "results" / "redteam_joint"
    spec = "ppo:training/models/redteam_joint.zip"
    block = comparison_table(results, "portfolio_snare", spec)
    page = (ROOT / "docs" / "learned-red-team.md").read_text(encoding="utf-8")
    assert replace_block(page, block, JOINT) == page, (
        "docs/learned-red-team.md's table differs from results/redteam_joint: run python -m navgame.bench.headline "
        f"results/redteam_joint docs/learned-red-team.md --compare portfolio_snare {spec}"
    )
    assert block.count("\n") >= 2 + 5, "a row per robot and scenario"
    assert replace_block(readme(), block, JOINT) == readme(), (
        "README's learned red-team table differs from results/redteam_joint: run python -m "
        f"navgame.bench.headline results/redteam_joint README.md --compare portfolio_snare {spec}"
    )
    from navgame.bench.config import parse_config

    fp = json.loads((results / "config.json").read_text())
    assert spec in fp["config"]["adversaries"]
    for shipped in ("redteam_joint.zip", "redteam_joint_distilled.zip"):  # the shipped files are there
        assert f"ppo:training/models/{shipped}" in fp["config"]["adversaries"]
        assert spec_digests(f"ppo:training/models/{shipped}")[f"training/models/{shipped}"] is not None
    # the fingerprint holds the model file's digest: the results are of the model shipped now
    assert parse_config(fp["config"]).fingerprint() == fp["fingerprint"], "results/redteam_joint is stale"


def test_replace_block_keeps_the_markers_and_needs_them():
    import pytest

    from navgame.bench.headline import replace_block

    text = f"a\n{START}\nold\n{END}\nb\n"
    assert replace_block(text, "new") == f"a\n{START}\nnew\n{END}\nb\n"
    with pytest.raises(ValueError, match="markers"):
        replace_block("no markers", "new")


def test_comparison_table_places_the_candidate_against_the_reference_interval(tmp_path):
    from navgame.bench.headline import comparison_table

    cols = "controller,adversary,scenario,ratio_min,ratio_max,status,threshold,ci_low,ci_high"
    rows = [
        "navfn:k=2,search,swarm4,1,8,crossed,5.0,4.5,5.5",
        "navfn:k=2,learned,swarm4,1,8,crossed,4.6,4.0,5.0",  # inside [4.5, 5.5]
        "navfn:k=10,search,swarm4,1,8,crossed,5.0,4.5,5.5",
        "navfn:k=10,learned,swarm4,1,8,never captures,nan,8,inf",  # beyond the sweep: above
        "navfn:k=1000,search,fig4,1,8,crossed,4.0,3.5,4.5",
        "navfn:k=1000,learned,fig4,1,8,crossed,2.0,1.5,2.5",  # below
        "navfn:k=1000,search,swarm4,1,8,never captures,nan,8,inf",
        "navfn:k=1000,learned,swarm4,1,8,never captures,nan,8,inf",
    ]
    (tmp_path / "thresholds.csv").write_text("\n".join([cols, *rows]) + "\n")
    table = comparison_table(tmp_path, "search", "learned").splitlines()
    verdicts = [line.rsplit("|", 2)[1].strip() for line in table[2:]]
    assert verdicts == [
        "inside its interval",
        "above its interval",
        "below its interval",
        "equal (both at the sweep's end)",
    ]


def marked_tables(kind: str) -> list[tuple[Path, str, str, Path]]:
    """Every ``<!-- NAME-KIND:start -->`` block of the docs: (page, its text, NAME, ``results/NAME``)."""
    found = []
    for page in sorted((ROOT / "docs").glob("*.md")):
        text = page.read_text(encoding="utf-8")
        for name in re.findall(rf"<!-- ([A-Za-z0-9_]+)-{kind}:start -->", text):
            found.append((page, text, name, ROOT / "results" / name))
    return found


@pytest.mark.parametrize(("kind", "minimum"), [("robust", 3), ("thresholds", 1), ("seeds", 1)])
def test_docs_results_tables_are_the_committed_results(kind: str, minimum: int) -> None:
    """Every ``<!-- NAME-robust:start -->`` (``-thresholds``) table of the docs is what ``results/NAME`` gives
    (``python -m navgame.bench.headline results/NAME PAGE --robust NAME``, or ``--thresholds NAME``, writes
    it): at least quick, default and k_sweep's robust tables, and the learned red team's seeds."""
    from navgame.bench import headline

    tables = marked_tables(kind)
    for page, text, name, results in tables:
        assert (results / f"{kind}.csv").is_file(), f"{page.name} shows results/{name}, which is not there"
        block = getattr(headline, f"{kind}_table")(results)
        assert headline.replace_block(text, block, getattr(headline, f"{kind}_markers")(name)) == text, (
            f"{page.name}'s {name} table differs from results/{name}: run python -m navgame.bench.headline "
            f"results/{name} docs/{page.name} --{kind} {name}"
        )
    assert len(tables) >= minimum


def test_docs_comparison_tables_of_named_runs_are_the_committed_results():
    """Every ``<!-- NAME-table:start -->`` comparison of the docs whose NAME is a folder of ``results/`` is what
    ``python -m navgame.bench.headline results/NAME PAGE --compare REFERENCE CANDIDATE --name NAME`` writes,
    the two specs read from the table's header."""
    from navgame.bench.headline import comparison_table, replace_block, table_markers

    tables = [t for t in marked_tables("table") if t[3].is_dir()]  # joint: results/redteam_joint, above
    for page, text, name, results in tables:
        start = text.index(f"<!-- {name}-table:start -->")
        header = text[start:].splitlines()[1]
        reference, candidate = re.findall(r"`([^`]+)`", header)[:2]
        block = comparison_table(results, reference, candidate)
        assert block.count("\n") >= 2, f"{page.name}'s {name} table has no rows"
        assert replace_block(text, block, table_markers(name)) == text, (
            f"{page.name}'s {name} table differs from results/{name}: run python -m navgame.bench.headline "
            f"results/{name} docs/{page.name} --compare {reference} {candidate} --name {name}"
        )
    assert len(tables) >= 1  # the learned red team on worlds it was not trained on


def test_thresholds_table_has_a_column_per_adversary_and_a_dash_for_a_missing_cell(tmp_path):
    from navgame.bench.headline import thresholds_table

    cols = "controller,adversary,scenario,ratio_min,ratio_max,status,threshold,ci_low,ci_high"
    rows = [
        "navfn:k=2,a,swarm4,1,8,crossed,2.5,2.25,2.75",
        "navfn:k=2,b,swarm4,1,8,always captures,nan,nan,nan",
        "navfn:k=2,a,fig4,1,8,crossed,1.5,1.25,1.75",
    ]
    (tmp_path / "thresholds.csv").write_text("\n".join([cols, *rows]) + "\n")
    assert thresholds_table(tmp_path).splitlines() == [
        "| robot | scenario | `a` | `b` |",
        "|---|---|---|---|",
        "| `navfn:k=2` | swarm4 | 2.50 [2.25, 2.75] | not reached (always captures: threshold < 1) |",
        "| `navfn:k=2` | fig4 | 1.50 [1.25, 1.75] | - |",
    ]


def test_each_results_folder_is_one_run_from_an_empty_directory():
    """A folder of results/ is one ``navgame bench`` invocation that simulated every episode (none reused from
    an earlier run or another commit), with the tables a reader needs."""
    import json

    for folder in sorted(p for p in (ROOT / "results").iterdir() if p.is_dir()):
        meta = json.loads((folder / "meta.json").read_text())
        runs = meta["invocations"]
        assert len(runs) == 1 and runs[0]["episodes_reused"] == 0 and not runs[0]["interrupted"], folder.name
        assert runs[0]["commit"] and runs[0]["code"] and meta["versions"], folder.name
        for f in ("report.md", "robust.csv", "summary.csv", "thresholds.csv", "config.json"):
            assert (folder / f).is_file(), f"results/{folder.name} lacks {f}"


def test_gated_residual_table_is_the_committed_results():
    """docs/red-team.md's gated-residual table is what ``results/redteam_gated`` gives (``python -m
    navgame.bench.headline results/redteam_gated docs/red-team.md --compare portfolio_snare SPEC --name gated``
    writes it): a row per robot of the run."""
    from navgame.bench.headline import comparison_table, replace_block, table_markers

    spec = "ppo:training/models/gated_portfolio.zip,base=portfolio_snare"
    block = comparison_table(ROOT / "results" / "redteam_gated", "portfolio_snare", spec)
    page = (ROOT / "docs" / "red-team.md").read_text(encoding="utf-8")
    assert block.count("\n") == 2 + 3, "a row per robot: navfn k = 2, 10, 1000 and the PPO robot"
    assert replace_block(page, block, table_markers("gated")) == page, (
        "docs/red-team.md's gated table differs from results/redteam_gated: run python -m navgame.bench.headline "
        f"results/redteam_gated docs/red-team.md --compare portfolio_snare {spec} --name gated"
    )


def test_seeds_table_formats_each_metric_and_counts_each_seeds_safety_collisions(tmp_path):
    """The across-seeds table: IQM [interval] per metric as ``seeds.csv`` gives it, each seed's threshold (one
    beyond the sweep as ``> 8``), and each seed's collisions against static and random obstacles at ratios >= 1
    summed from ``summary.csv`` by hand here (seed 1: 2 + 1; the ratio-0.5 cell and the swarm do not count)."""
    from navgame.bench.headline import seeds_table

    var = "ppo:runs/r/seed-*/model.zip"
    seeds = ["role,variant,scenario,against,seeds,metric,iqm,ci_low,ci_high,median,min,max,per_seed"]
    for metric, vals in (
        ("capture_rate", "0.61,0.6,0.62"),
        ("collision_rate", "0.05,0.04,0.06"),
        ("robust_threshold", "4.5,4.25,inf"),
    ):
        per = "4.25 4.5 inf" if metric == "robust_threshold" else "0.6 0.61 0.62"
        seeds.append(f"controller,{var},swarm4,every adversary,0 1 2,{metric},{vals},0,0,0,{per}")
    seeds.append(f"adversary,{var},swarm4,navfn:k=2,0 1 2,threshold,3,2,4,3,2,4,2 3 4")  # not a robot's row
    (tmp_path / "seeds.csv").write_text("\n".join(seeds) + "\n")
    summary = ["controller,adversary,scenario,speed_ratio,episodes,captures,collisions"]
    for seed, adv, ratio, coll in (
        (0, "static", 1.0, 0),
        (0, "random", 2.0, 1),
        (1, "static", 1.0, 2),
        (1, "random", 4.0, 1),
        (1, "random", 0.5, 5),
        (1, "swarm", 1.0, 7),
        (2, "static", 8.0, 0),
        (2, "random", 8.0, 0),
    ):
        summary.append(f"ppo:runs/r/seed-{seed}/model.zip,{adv},swarm4,{ratio},30,20,{coll}")
    summary.append("ppo:runs/r/seed-0/model.zip,static,swarm4,4.0,30,30,0")
    summary.append("ppo:runs/r/seed-1/model.zip,static,swarm4,4.0,30,30,0")
    summary.append("ppo:runs/r/seed-2/model.zip,static,swarm4,4.0,30,30,0")
    (tmp_path / "summary.csv").write_text("\n".join(summary) + "\n")
    th = "controller,adversary,scenario,ratio_min,ratio_max,status,threshold,ci_low,ci_high\n"
    (tmp_path / "thresholds.csv").write_text(th + "x,static,swarm4,1,8,crossed,2,1.5,2.5\n")
    lines = seeds_table(tmp_path).splitlines()
    assert len(lines) == 3
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells == [
        f"`{var}` (0, 1, 2)",
        "swarm4",
        "0.610 [0.600, 0.620]",
        "0.050 [0.040, 0.060]",
        "4.50 [4.25, > 8]",
        "4.25, 4.50, > 8",
        "1, 3, 0 (of 90)",
    ]
