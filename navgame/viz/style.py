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

import contextlib
import hashlib
import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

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
    import matplotlib

    matplotlib.rcParams.update(RC)  # type: ignore[arg-type]


@contextlib.contextmanager
def context() -> Iterator[None]:
    """``with context():`` figures created inside use :data:`RC` (no global change)."""
    import matplotlib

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
    "guard": "#7b4173",  # plum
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
    "guard": "8", "widecup": "H", "switch": "*", "pocket": "v", "shieldcup": "^", "ppo": "X",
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
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    lo, hi = (math.log(v) for v in NAVFN_K_RANGE)
    kk = float(k) if math.isfinite(float(k)) and k > 0 else 10.0
    u = min(1.0, max(0.0, (math.log(kk) - lo) / (hi - lo)))
    return str(to_hex(colormaps[NAVFN_CMAP](0.45 + 0.55 * u)))


def _hashed_color(name: str) -> str:
    """A stable colour for an unknown name (md5 of the name: the same in every process), never a red."""
    import colorsys

    h = hashlib.md5(name.encode()).digest()
    hue = 0.08 + 0.84 * (h[0] / 255.0)  # keep away from red (hue 0 / 1)
    sat = 0.55 + 0.35 * (h[1] / 255.0)
    val = 0.45 + 0.35 * (h[2] / 255.0)
    r, g, b = colorsys.hsv_to_rgb(hue, sat, val)
    return f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"


def color_of(kind: str, spec: str) -> str:
    """The colour of an adversary or controller spec, the same in every figure.

    :param kind: ``"adversary"`` or ``"controller"`` (also ``"robot"``, ``"target"``)
    :param spec: a spec string (``"swarm:nu1=3"``, ``"navfn:k=10"``, ``"ppo:runs/a.zip"``); options do not
        change the colour except ``navfn``'s ``k``
    :returns: a hex colour; unknown names get a stable hash colour (independent of order and process)
    """
    if kind == "robot":
        return ROBOT_COLOR
    if kind == "target":
        return TARGET_COLOR
    if kind not in ("adversary", "controller"):
        raise ValueError(f"kind must be 'adversary' or 'controller' (or 'robot', 'target'), got {kind!r}")
    name, opts = _spec_name(spec)
    if kind == "controller" and name == "navfn":
        try:
            k = float(opts.get("k", 10.0))
        except ValueError:
            k = 10.0
        return navfn_color(k)
    table = ADVERSARY_COLORS if kind == "adversary" else CONTROLLER_COLORS
    if name == "ppo" and kind == "adversary":
        model = _model_of(spec)
        if model:
            return _model_color(model)
    return table.get(name) or _hashed_color(f"{kind}:{name}")


def _model_of(spec: str) -> str:
    """The model file's stem of a ``ppo:PATH`` spec (``""`` without a path)."""
    rest = str(spec).strip().split(":", 1)[1:] or [""]
    return Path(rest[0].split(",")[0]).stem.lower()


def _model_color(model: str) -> str:
    """A shade of cyan fixed by the model file's stem (md5: the same in every process): hue from cyan to sky
    blue, value from medium to light (darker teal is ``leadcup``'s)."""
    import colorsys

    h = hashlib.md5(f"cyan:{model}".encode()).digest()
    hue = 0.50 + 0.10 * (h[0] / 255.0)
    val = 0.55 + 0.40 * (h[1] / 255.0)
    r, g, b = colorsys.hsv_to_rgb(hue, 0.85, val)
    return f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"


MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">", "h", "p", "*", "d", "8", "H")
"""The markers :func:`marker_of` picks from for names not in :data:`ADVERSARY_MARKERS`."""


def marker_of(kind: str, spec: str) -> str:
    """The line marker of an adversary or controller spec, the same in every figure (a fixed table for the
    packaged adversaries, ``o`` for controllers, a stable hash of the name otherwise)."""
    name, _opts = _spec_name(spec)
    if kind == "controller":
        return "o"
    if name == "ppo" and _model_of(spec):
        key = _model_of(spec)
    elif name in ADVERSARY_MARKERS:
        return ADVERSARY_MARKERS[name]
    else:
        key = name
    return MARKERS[hashlib.md5(f"cyan:{key}".encode()).digest()[2] % len(MARKERS)]


# ---------------------------------------------------------------------------------------------- labels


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
