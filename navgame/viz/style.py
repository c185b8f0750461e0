"""One style for every navgame figure: fonts, colours, axis labels, phi labels, saving PNG + PDF.

==========================  ===================================================================================
name                        what it gives
==========================  ===================================================================================
:data:`RC`, :func:`apply`,  matplotlib rcParams: fonts of at least :data:`MIN_FONT_PT` at the figure's intended
:func:`context`             width (figures are drawn at print size: :data:`FULL_WIDTH`, :data:`COLUMN_WIDTH`)
:func:`color_of`            ONE fixed colour per adversary and per controller, whatever the figure or the order
                            of a config (a fixed table; a stable hash of the name for unknown ones; a shade of
                            cyan per model file for learned ``ppo:PATH`` adversaries)
:func:`marker_of`           one fixed line marker per adversary likewise
:func:`identities`          a (colour, marker) pair per distinct spec of a figure, the same in every figure
:func:`labels_of`           labels that keep a spec's options and enough of a model's path to tell two apart
:func:`axis_labels`         ``x [cm]`` / ``y [cm]`` for the Sphero lab (``rho0 = 150`` cm), ``x / rho0`` else
:func:`phi_label`           ``phi`` with enough digits near 1 (``phi = 1 - 2.3e-04``, never ``1.000``)
:func:`save`                a PNG and a PDF beside it (or just the vector file asked for)
==========================  ===================================================================================

Colours: the target is red everywhere (:data:`TARGET_COLOR`, the certificate's convention), the robot blue
(:data:`ROBOT_COLOR`); no adversary or controller uses a red. ``navfn`` controllers are shades of a sequential
colormap on ``log k`` (:func:`navfn_color`).

Other figure code (``navgame.viz.bench_plots``) uses it as::

    from navgame.viz import style
    with style.context():
        fig = ...; ax.plot(x, y, color=style.color_of("adversary", spec), label=spec)
        fig.legend(..., loc="outside lower center")   # legends outside the data
    style.save(fig, out / "capture_vs_ratio.png")   # also capture_vs_ratio.pdf
"""

from __future__ import annotations

import colorsys
import contextlib
import hashlib
import math
import os
import textwrap
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
from matplotlib import colormaps
from matplotlib.colors import to_hex, to_rgb

from navgame.sim import DEFAULT_K

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from navgame.sim import SimParams

__all__ = [
    "MIN_FONT_PT",
    "FULL_WIDTH",
    "COLUMN_WIDTH",
    "DPI",
    "RC",
    "apply",
    "context",
    "color_of",
    "navfn_color",
    "marker_of",
    "identities",
    "label_of",
    "labels_of",
    "GENERIC_MODEL_NAMES",
    "ADVERSARY_COLORS",
    "ADVERSARY_MARKERS",
    "CONTROLLER_COLORS",
    "OUTCOME_COLORS",
    "ROBOT_COLOR",
    "TARGET_COLOR",
    "OBSTACLE_EDGE",
    "WORKSPACE_COLOR",
    "axis_labels",
    "length_unit",
    "phi_label",
    "save",
    "MAX_COLUMNS",
    "MIN_ANIMATION_PX",
    "MARKERS",
]

MIN_FONT_PT = 8.0
"""No text in a figure is smaller than this (points, at the figure's own size)."""
FULL_WIDTH = 7.0
"""A full-width (two-column) figure, inches: snapshot grids, phi(t)."""
COLUMN_WIDTH = 3.5
"""A one-column figure, inches: the certificate's contours."""
DPI = 200
"""PNG resolution (the PDF beside it is vector)."""
MAX_COLUMNS = 4
"""Panel grids have at most this many columns."""
MIN_ANIMATION_PX = 640
"""Animations are at least this many pixels wide."""

RC: dict[str, Any] = {
    "font.size": 8.0,
    "axes.titlesize": 8.5,
    "axes.labelsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "legend.fontsize": 8.0,
    "legend.title_fontsize": 8.0,
    "figure.titlesize": 9.0,
    "axes.linewidth": 0.6,
    "lines.linewidth": 1.2,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "xtick.major.size": 2.5,
    "ytick.major.size": 2.5,
    "axes.grid": False,
    "grid.alpha": 0.3,
    "legend.frameon": False,
    "savefig.dpi": DPI,
    "pdf.fonttype": 42,  # TrueType in PDFs (editable text)
    "svg.fonttype": "none",
}
"""The rcParams of every figure (fonts >= :data:`MIN_FONT_PT`)."""


def apply() -> None:
    """Set :data:`RC` in matplotlib's global rcParams (scripts; library code uses :func:`context`)."""
    matplotlib.rcParams.update(RC)  # type: ignore[arg-type]


@contextlib.contextmanager
def context() -> Iterator[None]:
    """``with context():`` figures created inside use :data:`RC` (no global change)."""
    with matplotlib.rc_context(RC):  # type: ignore[arg-type]
        yield


# -------------------------------------------------------------------------------------------- colours

ROBOT_COLOR = "#1f77b4"
"""The robot (and its trail)."""
TARGET_COLOR = "#d62728"
"""The target: red in every figure (the certificate's convention)."""
OBSTACLE_EDGE = "0.15"
"""Outline of the obstacles."""
WORKSPACE_COLOR = "black"
"""The workspace boundary."""

ADVERSARY_COLORS: dict[str, str] = {
    # scripted (navgame.policies.adversaries)
    "static": "#7f7f7f",  # grey
    "oscillate": "#ff7f0e",  # orange
    "circle": "#1b7837",  # dark green (the Sphero lab; intercept is the brighter green)
    "random": "#bcbd22",  # olive
    "swarm": "#9467bd",  # purple
    "blocker": "#8c564b",  # brown
    "chaser": "#f7b6d2",  # light pink (examples/plugins)
    # the red team (navgame.policies.redteam)
    "intercept": "#2ca02c",  # green
    "cage": "#393b79",  # indigo
    "cupguard": "#e377c2",  # pink
    "leadcup": "#00796b",  # dark teal
    "hugguard": "#637939",  # moss
    "wideguard": "#7b4173",  # plum
    "widecup": "#6b6ecf",  # periwinkle
    "switch": "#e7ba52",  # gold
    "pocket": "#ce6dbd",  # orchid
    "shieldcup": "#8c6d31",  # ochre
    "trap": "#843c39",  # dark brick (white-box MPC)
    "snare": "#ad494a",  # brick (the trap for high ratios)
    "portfolio": "#000000",  # black: the strongest (white box, per world the blocking member)
    "portfolio_snare": "#525252",  # dark grey: the same with snare
    # learned: ppo:PATH, a shade of cyan per model file (:func:`color_of`)
    "ppo": "#17becf",  # cyan
}
"""The adversaries' colours by name (the part of the spec before the first ``:``); a learned adversary
(``ppo:PATH``) gets a shade of cyan fixed by its model file, so that several models in one figure differ."""

ADVERSARY_MARKERS: dict[str, str] = {
    "static": "s", "oscillate": "^", "circle": "v", "random": "D", "swarm": "o", "blocker": "P",
    "chaser": "X", "intercept": ">", "cage": "h", "cupguard": "<", "leadcup": "d", "hugguard": "p",
    "wideguard": "8", "widecup": "H", "switch": "*", "pocket": "v", "shieldcup": "^", "ppo": "X",
    "trap": "x", "snare": "+", "portfolio": "*", "portfolio_snare": "P",
}  # fmt: skip
"""The adversaries' line markers by name (with the colour, they tell the lines of a panel apart)."""

CONTROLLER_COLORS: dict[str, str] = {
    "potential_field": "#9467bd",  # purple
    "greedy": "#8c564b",  # brown
    "orca": "#2ca02c",  # green
    "ppo": "#17becf",  # cyan
}
"""The controllers' colours by name; ``navfn`` is coloured by its k (:func:`navfn_color`)."""

OUTCOME_COLORS: dict[str, str] = {"capture": "#1b9e77", "collision": "#252525", "timeout": "#bdbdbd"}
"""Outcomes in the failure figures: collisions dark, timeouts light grey (legible in grey scale too)."""

NAVFN_CMAP = "Blues"
NAVFN_K_RANGE = (1.0, 1000.0)
"""``navfn`` colours: ``NAVFN_CMAP`` from 0.45 (k = 1) to 1.0 (k = 1000) on ``log k``."""


def _spec_name(spec: str) -> tuple[str, dict[str, str]]:
    """``"navfn:k=10"`` -> ``("navfn", {"k": "10"})``; module paths (``pkg.mod:Class:...``) keep ``pkg.mod:Class``."""
    parts = str(spec).strip().split(":")
    name = parts[0]
    rest = parts[1:]
    if "." in name and rest and "=" not in rest[0]:  # package.module:Class[:opts]
        name, rest = f"{name}:{rest[0]}", rest[1:]
    opts: dict[str, str] = {}
    for chunk in ",".join(rest).split(","):
        if "=" in chunk:
            key, val = chunk.split("=", 1)
            opts[key.strip()] = val.strip()
    return name.strip().lower(), opts


def navfn_color(k: float) -> str:
    """The colour of a ``navfn`` controller at ``k``: a sequential colormap on ``log k``."""
    lo, hi = (math.log(v) for v in NAVFN_K_RANGE)
    kk = float(k) if math.isfinite(float(k)) and k > 0 else DEFAULT_K
    u = min(1.0, max(0.0, (math.log(kk) - lo) / (hi - lo)))
    return str(to_hex(colormaps[NAVFN_CMAP](0.45 + 0.55 * u)))


def _hashed_color(name: str) -> str:
    """A stable colour for an unknown name (md5 of the name: the same in every process), never a red."""
    h = hashlib.md5(name.encode()).digest()
    hue = 0.08 + 0.84 * (h[0] / 255.0)  # keep away from red (hue 0 / 1)
    sat = 0.55 + 0.35 * (h[1] / 255.0)
    val = 0.45 + 0.35 * (h[2] / 255.0)
    r, g, b = colorsys.hsv_to_rgb(hue, sat, val)
    return f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"


def _family(kind: str, spec: str) -> tuple[str, bool]:
    """The colour of ``spec``'s family (its name; ``navfn`` by ``k``; a learned ``ppo:PATH`` by its model)
    and whether ``spec`` says more than the family does (options, a wrapped model): then it is shaded."""
    name, opts = _spec_name(spec)
    if kind == "controller" and name == "navfn":
        try:
            k = float(opts.pop("k", DEFAULT_K))
        except ValueError:
            k = DEFAULT_K
        return navfn_color(k), bool(opts)
    table = ADVERSARY_COLORS if kind == "adversary" else CONTROLLER_COLORS
    model = _model_of(spec) if name == "ppo" else ""
    if model:
        return _model_color(model), bool(opts)
    return table.get(name) or _hashed_color(f"{kind}:{name}"), bool(opts) or _model_of(spec) != ""


def _shade(color: str, key: str) -> str:
    """``color`` lighter or darker by an amount fixed by ``key`` (md5), its hue kept: a variant of a family."""
    h = hashlib.md5(f"shade:{key}".encode()).digest()
    hue, light, sat = colorsys.rgb_to_hls(*to_rgb(color))
    step = (0.10 + 0.14 * h[0] / 255.0) * (1 if h[1] % 2 else -1)
    if not 0.18 <= light + step <= 0.82:
        step = -step
    r, g, b = colorsys.hls_to_rgb(hue, min(0.82, max(0.18, light + step)), sat)
    return str(to_hex((r, g, b)))


def color_of(kind: str, spec: str) -> str:
    """The colour of an adversary or controller spec, the same in every figure.

    :param kind: ``"adversary"`` or ``"controller"`` (also ``"robot"``, ``"target"``)
    :param spec: a spec string (``"swarm:nu1=3"``, ``"navfn:k=10"``, ``"ppo:runs/a.zip"``)
    :returns: a hex colour. The family's colour (a fixed table by name; ``navfn`` by its ``k``; a learned
        ``ppo:PATH`` a shade of cyan by its model; unknown names a stable hash) for the bare name; a spec with
        options (``trap:k=2``) or a wrapped model gets a shade of its family's colour fixed by the full spec
        string, so it differs from the bare name. :func:`identities` makes the pairs of a figure distinct.
    """
    if kind == "robot":
        return ROBOT_COLOR
    if kind == "target":
        return TARGET_COLOR
    if kind not in ("adversary", "controller"):
        raise ValueError(f"kind must be 'adversary' or 'controller' (or 'robot', 'target'), got {kind!r}")
    color, variant = _family(kind, spec)
    return _shade(color, f"{kind}:{_canonical(spec)}") if variant else color


def _canonical(spec: str) -> str:
    """The spec as identity: stripped, ``./`` path prefixes dropped (``ppo:./a.zip`` is ``ppo:a.zip``)."""
    return str(spec).strip().replace(":./", ":")


def _model_of(spec: str) -> str:
    """The model of a spec naming a ``.zip`` file (``ppo:PATH``, also wrapped: ``nfsafe:ppo:PATH,...``): its
    stem, or ``parent/stem`` for a generic stem (``seed-0/model``); ``""`` without a path."""
    parts = [p for p in str(spec).strip().split(":")[1:] if p]
    for part in parts:
        path = part.split(",")[0]
        if path.endswith(".zip") or "/" in path:
            p = Path(path)
            stem = p.stem.lower()
            if stem in GENERIC_MODEL_NAMES and p.parent.name:
                return f"{p.parent.name.lower()}/{stem}"
            return stem
    return ""


def _model_color(model: str) -> str:
    """A shade of cyan fixed by the model (md5: the same in every process): hue from cyan to sky blue, value
    from medium to light (darker teal is ``leadcup``'s)."""
    h = hashlib.md5(f"cyan:{model}".encode()).digest()
    hue = 0.50 + 0.10 * (h[0] / 255.0)
    val = 0.55 + 0.40 * (h[1] / 255.0)
    r, g, b = colorsys.hsv_to_rgb(hue, 0.85, val)
    return f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"


MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">", "h", "p", "*", "d", "8", "H")
"""The markers :func:`marker_of` picks from for specs not in :data:`ADVERSARY_MARKERS`."""


def marker_of(kind: str, spec: str) -> str:
    """The line marker of an adversary or controller spec, the same in every figure: the fixed table for a
    packaged adversary's bare name, ``o`` for a bare controller (``navfn`` at any ``k``), else a stable hash
    of the full spec string (so ``trap`` and ``trap:k=2`` differ)."""
    name, opts = _spec_name(spec)
    if kind == "controller":
        if name == "navfn":
            opts.pop("k", None)
        if not opts and not _model_of(spec):
            return "o"
    elif not opts and name in ADVERSARY_MARKERS and not _model_of(spec):
        return ADVERSARY_MARKERS[name]
    return MARKERS[hashlib.md5(f"marker:{kind}:{_canonical(spec)}".encode()).digest()[2] % len(MARKERS)]


def identities(kind: str, specs: Iterable[str]) -> dict[str, tuple[str, str]]:
    """``{spec: (colour, marker)}`` for the specs of one figure: :func:`color_of` and :func:`marker_of`, and
    where two distinct specs would share both, the later in sorted order takes the next free marker (after
    every marker, a further shade of its colour). Every distinct spec gets its own pair; the result depends
    only on the *set* of specs (not their order), so figures drawing the same specs agree."""
    out: dict[str, tuple[str, str]] = {}
    taken: set[tuple[str, str]] = set()
    for spec in sorted(set(specs)):
        color, marker = color_of(kind, spec), marker_of(kind, spec)
        start = MARKERS.index(marker) if marker in MARKERS else -1
        tries = 0
        while (color, marker) in taken:
            tries += 1
            if tries % len(MARKERS) == 0:
                color = _shade(color, f"{spec}#{tries}")
            marker = MARKERS[(start + tries) % len(MARKERS)]
        taken.add((color, marker))
        out[spec] = (color, marker)
    return out


GENERIC_MODEL_NAMES = ("model", "best_model")
"""Model file stems that say nothing alone: their label keeps the run directory (``seed-0/model``)."""


def label_of(spec: str, depth: int = 0) -> str:
    """A spec shortened for a label: model paths to their file's stem (``ppo:runs/a.zip`` -> ``ppo:a``; a
    generic stem keeps its directory, ``ppo:runs/r/seed-0/model.zip`` -> ``ppo:seed-0/model``), ``depth``
    more directories kept, options kept (``nfsafe:ppo:models/a.zip,layer=0.1`` -> ``nfsafe:ppo:a,layer=0.1``;
    ``trap:k=2`` stays ``trap:k=2``)."""
    spec = _canonical(spec)
    if "/" not in spec:
        return spec
    head, _slash, tail = spec.rpartition("/")
    name, comma, opts = tail.partition(",")
    stem = name.removesuffix(".zip")
    prefix, _colon, path = head.rpartition(":")
    parts = path.split("/") if path else []
    keep = depth + (1 if stem in GENERIC_MODEL_NAMES else 0)
    kept = parts[len(parts) - min(keep, len(parts)) :]
    short = "/".join([*kept, stem])
    return f"{prefix}:{short}{comma}{opts}" if prefix else f"{short}{comma}{opts}"


def labels_of(specs: Iterable[str]) -> dict[str, str]:
    """``{spec: label}`` for the specs of one figure: :func:`label_of`, with as many more directories of a
    model's path as it takes to tell two specs apart (two ``DIR/model.zip`` of different runs)."""
    uniq = list(dict.fromkeys(specs))
    depth = dict.fromkeys(uniq, 0)
    for _ in range(64):
        labels = {s: label_of(s, depth[s]) for s in uniq}
        seen: dict[str, list[str]] = {}
        for s, lab in labels.items():
            seen.setdefault(lab, []).append(s)
        clash = [s for group in seen.values() if len(group) > 1 for s in group]
        grown = [s for s in clash if label_of(s, depth[s] + 1) != labels[s]]
        if not grown:
            break
        for s in grown:
            depth[s] += 1
    return {s: labels[s] if list(labels.values()).count(labels[s]) == 1 else _canonical(s) for s in uniq}


# ---------------------------------------------------------------------------------------------- labels


def wrap_title(text: str, width_in: float, pt: float) -> str:
    """``text`` wrapped to fit ``width_in`` inches at ``pt`` points (about 0.55 pt per character)."""
    return textwrap.fill(text, max(20, int(width_in * 72 / (0.55 * pt))))


def length_unit(params: SimParams) -> str:
    """``"cm"`` for a world in centimetres (the Sphero lab, ``rho0 = 150``), ``""`` for one at ``rho0 = 1``."""
    return "" if math.isclose(params.rho0, 1.0) else "cm"


def axis_labels(params: SimParams) -> tuple[str, str]:
    """``("x [cm]", "y [cm]")`` for the lab, ``("x / rho0", "y / rho0")`` otherwise."""
    unit = length_unit(params)
    if unit:
        return f"x [{unit}]", f"y [{unit}]"
    return r"$x\,/\,\rho_0$", r"$y\,/\,\rho_0$"


def phi_label(phi: float, prefix: str = r"$\varphi$ = ") -> str:
    """phi with enough digits to tell values near 1 apart: ``0.412``, ``0.9930``, ``1 - 2.3e-04``."""
    if not math.isfinite(phi):
        return f"{prefix}nan"
    if phi >= 0.999:
        gap = 1.0 - phi
        return f"{prefix}1 - {gap:.1e}" if gap > 0 else f"{prefix}1"
    if phi >= 0.99:
        return f"{prefix}{phi:.4f}"
    if 0 < phi < 1e-3:
        return f"{prefix}{phi:.1e}"
    return f"{prefix}{phi:.3f}"


# ---------------------------------------------------------------------------------------------- saving


def save(fig: Figure, path: str | Path, *, vector: str = "pdf", dpi: float | None = None) -> list[Path]:
    """Write ``fig`` to ``path`` and, for a raster ``path`` (``.png``), a ``vector`` copy beside it
    (``.pdf`` or ``.svg``, same stem); each file is written atomically, without a creation date (the same
    figure gives the same bytes, so regenerated figures in docs/ do not churn). Returns the paths written."""
    out = Path(path)
    paths = [out]
    if out.suffix.lower() not in (".pdf", ".svg"):
        if vector not in ("pdf", "svg"):
            raise ValueError(f"vector must be 'pdf' or 'svg', got {vector!r}")
        paths.append(out.with_suffix(f".{vector}"))
    for p in paths:
        tmp = p.with_name(f".{p.stem}.{os.getpid()}.tmp{p.suffix}")
        undated = {".pdf": {"CreationDate": None}, ".svg": {"Date": None}}.get(p.suffix.lower())
        fig.savefig(tmp, dpi=dpi if dpi is not None else fig.dpi, metadata=undated)
        os.replace(tmp, p)
    return paths
