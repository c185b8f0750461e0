"""One registry for every kind of plug-in: scenarios, adversaries, controllers and target motions.

A *spec string* names a registered entry and its options: ``"swarm:nu1=3,nu2=5"``, ``"navfn:k=10"``,
``"ppo:training/models/ppo_swarm4_r3.zip"`` (an option without ``=`` is a positional argument, here a path).
A spec of the form ``"package.module:Class"`` or ``"package.module:Class:key=value,..."`` names a class that is
not registered at all: it is imported from ``package.module`` (anything on ``sys.path``; the ``navgame``
command puts the current directory there, a bench config's own folder too (:func:`add_search_path`), and its
worker processes and Ray tasks inherit both). Such specs work
wherever a spec works: TOML configs, the command line, environment keyword arguments, ``--jobs N`` and
``--backend ray`` (every worker rebuilds objects from the spec string itself).

===========================  ===============================  =======================================
kind                         built-ins registered by          third-party entry-point group
===========================  ===============================  =======================================
``scenario``                 :mod:`navgame.game.scenarios`    ``navgame.scenarios``
``adversary``                :mod:`navgame.policies`          ``navgame.adversaries``
``controller``               :mod:`navgame.policies`          ``navgame.controllers``
``motion``                   :mod:`navgame.policies`          ``navgame.motions``
``command``                  :mod:`navgame.cli`               ``navgame.commands``
===========================  ===============================  =======================================

An installed package registers its plug-ins in its ``pyproject.toml``::

    [project.entry-points."navgame.adversaries"]
    chaser = "mypackage.chaser:Chaser"

and ``navgame list adversaries`` shows them; nothing is imported until an entry is built or listed. In
Python, :func:`register` does the same for one process (use a ``module:Class`` spec to reach worker
processes).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import inspect
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "add_search_path",
    "KINDS",
    "Entry",
    "Preset",
    "RegistryError",
    "parse_spec",
    "register",
    "resolve",
    "build",
    "names",
    "entries",
    "options_of",
]

KINDS: dict[str, str] = {
    "scenario": "navgame.scenarios",
    "adversary": "navgame.adversaries",
    "controller": "navgame.controllers",
    "motion": "navgame.motions",
    "command": "navgame.commands",
}
"""Kind -> entry-point group."""

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_CLASS = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")  # attr or attr.attr
_PLURAL = {
    "scenario": "scenarios",
    "adversary": "adversaries",
    "controller": "controllers",
    "motion": "motions",
    "command": "commands",
}


class RegistryError(ValueError):
    """An unknown name, a bad option or a spec that does not parse; the message names the fix."""


@dataclass(frozen=True)
class Preset:
    """A registered name for another entry with some of its options set: data, not a subclass.

    ``register("adversary", "cupguard", Preset("cupguard", HugGuard, {"priority": 3.0, "route": False}))``
    makes ``"cupguard:lead=0.3"`` build ``HugGuard(priority=3.0, route=False, lead=0.3)`` whose ``name`` is
    ``"cupguard"`` (so its ``spec()`` rebuilds it); ``navgame list`` shows the base's options with the
    preset's defaults."""

    name: str
    base: Any
    """The class or factory it presets (not a lazy string)."""
    options: dict[str, Any] = dataclasses.field(hash=False)
    doc: str = ""

    def __call__(self, *args: Any, **opts: Any) -> Any:
        if not isinstance(self.base, type):  # a factory
            obj = self.base(*args, **{**self.options, **opts})
        else:  # named before its __init__ runs, so that its checks' messages name the preset
            cls: Any = self.base
            obj = cls.__new__(cls)
            obj.name = self.name
            obj.__init__(*args, **{**self.options, **opts})
        obj.name = self.name
        return obj


@dataclass(frozen=True)
class Entry:
    """One registered name: what it builds and a one-line description."""

    kind: str
    name: str
    target: Any
    """A class or factory, or a lazy ``"package.module:attr"`` string."""
    doc: str = ""
    source: str = "navgame"
    """Who registered it: ``navgame``, an entry-point distribution, or ``python``."""

    def load(self) -> Any:
        """The class or factory (imports a lazy target)."""
        return _import_target(self.target) if isinstance(self.target, str) else self.target

    def summary(self) -> str:
        """The one-line description: ``doc``, else the first line of the target's docstring."""
        if self.doc:
            return self.doc
        if isinstance(self.target, Preset) and self.target.doc:
            return self.target.doc
        try:
            obj = self.load()
        except Exception as exc:  # noqa: BLE001 - a listing must not die on one broken plug-in
            return f"(unavailable: {exc})"
        return (inspect.getdoc(obj) or "").strip().split("\n")[0]


_REG: dict[str, dict[str, Entry]] = {k: {} for k in KINDS}
_LOADED_GROUPS: set[str] = set()


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise RegistryError(f"unknown kind {kind!r}; choose one of {sorted(KINDS)}")


def register(kind: str, name: str, target: Any, *, doc: str = "", source: str = "python") -> None:
    """Register ``target`` (a class, a factory, or a lazy ``"package.module:attr"`` string) as ``name``.

    Registering a name again replaces it (the last registration wins), so a plug-in may override a built-in.
    """
    _check_kind(kind)
    if not (isinstance(name, str) and _IDENT.match(name.replace("-", "_"))):
        raise RegistryError(f"{kind} names are identifiers such as 'chaser', got {name!r}")
    if isinstance(target, str) and ":" not in target:
        raise RegistryError(f"a lazy target is 'package.module:attr', got {target!r}")
    _REG[kind][name] = Entry(kind, name, target, doc, source)


def _load_entry_points(kind: str) -> None:
    group = KINDS[kind]
    if group in _LOADED_GROUPS:
        return
    _LOADED_GROUPS.add(group)
    for ep in importlib.metadata.entry_points(group=group):
        if ep.name not in _REG[kind]:  # code registration wins over metadata
            dist = ep.dist.name if ep.dist is not None else "entry point"
            _REG[kind][ep.name] = Entry(kind, ep.name, ep.value, "", dist)


def add_search_path(folder: str | os.PathLike[str]) -> None:
    """Make ``package.module:Class`` specs find modules in ``folder`` (e.g. a ``chaser.py`` beside a bench
    config, whatever the current directory): its absolute path goes on ``sys.path`` of this process and on
    ``PYTHONPATH``, which worker processes and Ray tasks started afterwards inherit. Idempotent."""
    path = str(Path(folder).resolve())
    if path not in sys.path:
        sys.path.insert(0, path)
        importlib.invalidate_caches()
    parts = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    if path not in parts:
        os.environ["PYTHONPATH"] = os.pathsep.join([path, *parts])  # first, as on sys.path


def _import_target(target: str) -> Any:
    mod_name, _, attr = target.partition(":")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise RegistryError(
            f"cannot import module {mod_name!r} for {target!r} ({exc}); put it in the current directory or on "
            "PYTHONPATH, or install the package that provides it"
        ) from exc
    obj: Any = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise RegistryError(f"module {mod_name!r} has no {attr!r} (from {target!r})")
        obj = getattr(obj, part)
    return obj


def names(kind: str) -> list[str]:
    """The registered names of ``kind`` (built-ins and entry points), sorted."""
    _check_kind(kind)
    _load_entry_points(kind)
    return sorted(_REG[kind])


def entries(kind: str) -> list[Entry]:
    """The registered entries of ``kind``, sorted by name."""
    return [_REG[kind][n] for n in names(kind)]


def _value(text: str) -> Any:
    t = text.strip()
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("inf", "+inf"):
        return float("inf")
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        return t


def parse_spec(spec: str) -> tuple[str, list[Any], dict[str, Any]]:
    """``"swarm:nu1=3,nu2=9"`` -> ``("swarm", [], {"nu1": 3, "nu2": 9})``; ``"ppo:PATH"`` -> ``("ppo",
    ["PATH"], {})``; ``"pkg.mod:Class:gain=2"`` -> ``("pkg.mod:Class", [], {"gain": 2})``."""
    if not isinstance(spec, str) or not spec.strip():
        raise RegistryError(f"expected a non-empty spec string like 'swarm:nu1=3', got {spec!r}")
    name, _, rest = spec.strip().partition(":")
    name = name.strip()
    head, _, tail = rest.partition(":")
    if head.strip() and _CLASS.match(head.strip()) and _is_module_path(name):
        name, rest = f"{name}:{head.strip()}", tail  # "package.module:Class[:options]"
    args: list[Any] = []
    opts: dict[str, Any] = {}
    if rest.strip():
        for item in rest.split(","):
            key, eq, val = item.partition("=")
            if not eq:
                if opts:
                    raise RegistryError(f"positional option {item!r} after key=value options in {spec!r}")
                args.append(item.strip())
                continue
            if not key.strip():
                raise RegistryError(f"bad option {item!r} in {spec!r}: write key=value, e.g. '{name}:gain=2'")
            opts[key.strip()] = _value(val)
    return name, args, opts


def _is_module_path(name: str) -> bool:
    """Does ``name`` read as a module path rather than a registered name? (``mymodule``, ``pkg.sub``; it is
    imported, with an error that says so if it cannot be, when the spec is built)"""
    if not all(_IDENT.match(p) for p in name.split(".")):
        return False
    for kind in _REG:
        _load_entry_points(kind)
    return not any(name in _REG[k] for k in _REG)


def options_of(target: Any) -> list[tuple[str, Any, str]]:
    """(name, default, one-line doc) of each option a class or factory takes (dataclass fields first)."""
    if isinstance(target, Preset):
        return [(n, target.options.get(n, d), doc) for n, d, doc in options_of(target.base)]
    if dataclasses.is_dataclass(target) and isinstance(target, type):
        out = []
        for f in dataclasses.fields(target):
            if not f.init:
                continue
            default = f.default if f.default is not dataclasses.MISSING else None
            out.append((f.name, default, ""))
        return out
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return []
    return [
        (p.name, None if p.default is inspect.Parameter.empty else p.default, "")
        for p in sig.parameters.values()
        if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]


def resolve(kind: str, name: str) -> Any:
    """The class or factory registered as ``name`` (or named ``package.module:Class``)."""
    _check_kind(kind)
    _load_entry_points(kind)
    if name in _REG[kind]:
        return _REG[kind][name].load()
    if ":" in name:
        return _import_target(name)
    raise RegistryError(
        f"unknown {kind} {name!r}; choose one of {names(kind)} (`navgame list {_PLURAL[kind]}`), or name a "
        "class as 'package.module:Class'"
    )


def build(kind: str, spec: str, **extra: Any) -> Any:
    """Instantiate the entry a spec names with its options (``extra`` keyword arguments added).

    Unknown names and options are a :class:`RegistryError` that lists the choices.
    """
    name, args, opts = parse_spec(spec)
    target = resolve(kind, name)
    opts.update(extra)
    allowed = [o[0] for o in options_of(target)]
    takes_kwargs = _takes_var_keyword(target)
    unknown = set(opts) - set(allowed)
    if unknown and not takes_kwargs:
        raise RegistryError(f"unknown option(s) {sorted(unknown)} for {kind} {name!r}; it takes {allowed}")
    try:
        return target(*args, **opts)
    except RegistryError:
        raise
    except (TypeError, ValueError) as exc:
        raise RegistryError(f"bad {kind} spec {spec!r}: {exc}") from exc


def _takes_var_keyword(target: Callable[..., Any]) -> bool:
    if isinstance(target, Preset):
        return _takes_var_keyword(target.base)
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return False
    return any(p.kind == p.VAR_KEYWORD for p in sig.parameters.values())
