"""``meta.json`` of a benchmark output DIR: provenance, seeds, the horizon rule, and every invocation.

A sweep may take several invocations (interrupted, then resumed): each appends its record to
``invocations`` (also an interrupted one, with ``"interrupted": true``), and ``totals`` adds them up.

=====================  =====================================================================================
key                    meaning
=====================  =====================================================================================
``invocations``        one record per invocation, oldest first: ``started``, ``finished``, ``commit`` (git),
                       ``uncommitted`` (the tracked files that differed from it as the sweep started, the
                       output folder aside: :func:`navgame.provenance.git_changes`; ``[]``: exactly the
                       commit), ``code`` (:func:`navgame.provenance.code_digest`), ``wall_s``, ``sim_wall_s``, ``jobs``,
                       ``backend``, ``episodes_run`` (simulated by it), ``episodes_reused``, ``episodes_per_s``,
                       ``command``, ``interrupted``
``totals``             over every invocation: ``invocations``, ``interrupted``, ``wall_s``, ``sim_wall_s``,
                       ``episodes_simulated``, ``episodes_per_s`` (simulated episodes / simulation time)
``wall_s``             the total wall time (``totals.wall_s``)
``episodes_simulated`` the total simulated (``totals.episodes_simulated``; critical mode: with the bisection)
=====================  =====================================================================================
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from navgame.bench.config import SEED_STRIDE, BenchConfig
from navgame.game import scenarios
from navgame.provenance import BENCHMARK_VERSION, code_digest, versions

__all__ = ["horizon_rule", "totals", "meta", "history"]


def horizon_rule(cfg: BenchConfig) -> dict[str, Any]:
    """The speed and horizon rule of every scenario of ``cfg`` (``meta.json``'s ``horizon_rule``): the robot's
    speed is fixed, the obstacles' cap is ``v_robot_max / r``, and the horizon in seconds and in multiples of
    the longest unobstructed crossing ``2 rho0 / v_robot_max``."""
    out: dict[str, Any] = {
        "rule": "the robot's speed cap is fixed; the obstacles' cap is v_robot_max / speed_ratio; the horizon "
        "is the same at every ratio, so a timeout means the robot was blocked"
    }
    for name in cfg.scenarios:
        p = scenarios.make(name, **cfg.scenario_kwargs(name)).params
        seconds = p.horizon * p.dt
        crossing = 2 * p.rho0 / p.v_robot_max
        out[name] = {
            "v_robot_max": p.v_robot_max,
            "v_obstacle_max": f"v_robot_max / speed_ratio = {p.v_robot_max:g} / r",
            "dt": p.dt,
            "horizon_steps": p.horizon,
            "horizon_s": round(seconds, 6),
            "crossing_s": round(crossing, 6),
            "horizon_crossings": round(seconds / crossing, 3),
        }
    return out


def totals(history: list[dict[str, Any]]) -> dict[str, Any]:
    """``meta.json``'s ``totals``: the invocation records ``history`` added up."""
    run = sum(int(h.get("episodes_run") or 0) for h in history)
    sim = sum(float(h.get("sim_wall_s") or 0.0) for h in history if h.get("episodes_run"))
    return {
        "invocations": len(history),
        "interrupted": sum(1 for h in history if h.get("interrupted")),
        "wall_s": round(sum(float(h.get("wall_s") or 0.0) for h in history), 3),
        "sim_wall_s": round(sum(float(h.get("sim_wall_s") or 0.0) for h in history), 3),
        "episodes_simulated": run,
        "episodes_per_s": round(run / sim, 2) if run and sim > 0 else None,
    }


def meta(cfg: BenchConfig, previous: list[dict[str, Any]], this: dict[str, Any]) -> dict[str, Any]:
    """``meta.json``: the run's provenance, seeds and speed over every invocation (``previous`` ones, then
    ``this``, the latest)."""
    every = [*previous, this]
    tot = totals(every)
    return {
        "name": cfg.name,
        "description": cfg.description,
        "benchmark_version": BENCHMARK_VERSION,
        "fingerprint": cfg.fingerprint(),
        "code": code_digest(),
        "versions": versions(),
        "cpu_count": os.cpu_count(),
        "config": cfg.to_dict(),
        "seeds": {
            "base_seed": cfg.seed,
            "rule": f"episode e of every cell runs with seed base_seed * {SEED_STRIDE} + e",
            "first": cfg.seed * SEED_STRIDE,
            "last": cfg.seed * SEED_STRIDE + cfg.episodes - 1,
        },
        "mode": cfg.mode,
        "horizon_rule": horizon_rule(cfg),
        "episodes_total": cfg.total_episodes,
        "episodes_simulated": tot["episodes_simulated"],
        "cells": cfg.total_episodes // cfg.episodes,
        "wall_s": tot["wall_s"],
        "episodes_per_s": tot["episodes_per_s"],
        "totals": tot,
        "invocations": every,
    }


def history(meta_path: Path) -> list[dict[str, Any]]:
    """The invocations recorded in an existing ``meta.json`` (none if it is missing or unreadable)."""
    if not meta_path.exists():
        return []
    try:
        return list(json.loads(meta_path.read_text()).get("invocations", []))
    except (json.JSONDecodeError, AttributeError, TypeError):
        return []
