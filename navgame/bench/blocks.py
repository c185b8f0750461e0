"""Per-start blocks: for each robot, scenario and ratio, the starts each adversary blocks and their union.

A start is *blocked* by an adversary when its episode does not end in a capture (timeout or collision). Every
adversary of a grid sweep plays the same starts (the same episode indices and seeds) in a cell, so the sets
compare start by start: ``blocks.csv`` has one row per (controller, scenario, speed_ratio, adversary) with the
number of starts it blocks, how many of them no other adversary blocks (``only``), and the union over the
suite's adversaries; a reader sees what each method adds to the red team.

==================  ==================================================================================
column              meaning
==================  ==================================================================================
controller, scenario, speed_ratio, adversary   the cell
starts              starts played in the cell (the episodes common to every adversary of the group)
blocked             starts this adversary blocks
only                starts this adversary blocks and no other adversary of the group does
union               starts some adversary of the group blocks (the same on every row of the group)
==================  ==================================================================================
"""

from __future__ import annotations

from collections import defaultdict

__all__ = ["BLOCK_COLUMNS", "block_rows", "blocks_markdown"]

BLOCK_COLUMNS = ["controller", "scenario", "speed_ratio", "adversary", "starts", "blocked", "only", "union"]
_CAPTURE = "capture"  # navgame.sim.OUTCOME_NAMES[CAPTURE], as episodes.csv writes it


def _captured(outcome: str) -> bool:
    """``outcome`` as written in episodes.csv (its name) is a capture."""
    return outcome == _CAPTURE


def block_rows(episodes: list[dict[str, str]]) -> list[list[str]]:
    """``blocks.csv`` rows (``BLOCK_COLUMNS``) from ``episodes.csv`` rows (dicts), in first-seen order."""
    groups: dict[tuple[str, str, str], dict[str, dict[str, bool]]] = defaultdict(dict)
    for r in episodes:
        key = (r["controller"], r["scenario"], r["speed_ratio"])
        groups[key].setdefault(r["adversary"], {})[r["episode"]] = not _captured(r["outcome"])
    out = []
    for (ctrl, scen, ratio), by_adv in groups.items():
        common = set.intersection(*(set(v) for v in by_adv.values()))
        union = {e for e in common if any(v[e] for v in by_adv.values())}
        for adv, v in by_adv.items():
            mine = {e for e in common if v[e]}
            others = {e for e in common if any(w[e] for a, w in by_adv.items() if a != adv)}
            out.append([ctrl, scen, ratio, adv, str(len(common)), str(len(mine)), str(len(mine - others)),
                        str(len(union))])  # fmt: skip
    return out


def blocks_markdown(rows: list[dict[str, str]], top: int = 6) -> list[str]:
    """A report section: per robot and ratio, the union of blocked starts and the adversaries that block the
    most (with the starts only they block)."""
    if not rows:
        return []
    lines = [
        "## Blocked starts: each adversary and the union",
        "",
        "Per robot and ratio, starts blocked by the whole suite (union) and by its strongest adversaries, "
        "with the starts only that adversary blocks in brackets (`blocks.csv`).",
        "",
        "| controller | scenario | ratio | union | strongest (blocked [only]) |",
        "|---|---|---|---|---|",
    ]
    groups: dict[tuple[str, str, str], list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        groups[(r["controller"], r["scenario"], r["speed_ratio"])].append(r)
    for (ctrl, scen, ratio), rs in groups.items():
        rs = sorted(rs, key=lambda r: (-int(r["blocked"]), -int(r["only"])))[:top]
        best = ", ".join(f"`{r['adversary']}` {r['blocked']} [{r['only']}]" for r in rs)
        lines.append(
            f"| `{ctrl}` | {scen} | {float(ratio):.3g} | {rs[0]['union']} of {rs[0]['starts']} | {best} |"
        )
    return lines + [""]
