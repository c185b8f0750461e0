"""The layering rules of docs/ARCHITECTURE.md, checked on the source (an AST walk, independent of imports):

* no import cycle among the modules of ``navgame``, ``baselines`` and ``training`` — counting *every* import,
  function-local ones included, so a cycle cannot be dodged by importing lazily;
* ``navgame`` never imports ``baselines`` or ``training`` (not even by an import string): they plug in
  through entry points;
* no private name (``_x``) of one module is imported or used as ``module._x`` by another;
* the layers inside ``navgame`` point down: a module imports nothing from a layer above its own;
* at most :data:`MAX_FUNCTION_LOCAL_IMPORTS` function-local imports in all (optional dependencies and the few
  a module must not pay on import, each with its reason);
* no module writes ``os.environ`` when it is imported (entry functions do), but the exceptions of
  :data:`ENVIRON_AT_IMPORT`, each with its reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("navgame", "baselines", "training")

# navgame's layers, bottom first; a module may import its own layer and the ones below
LAYERS = [
    {"navgame.provenance", "navgame.registry", "navgame.jit", "navgame.compat", "navgame.core"},
    {"navgame.sim"},
    {"navgame.policies"},
    {"navgame.game"},
    {"navgame.certify"},
    {"navgame.viz"},
    {"navgame.envs", "navgame.bench"},
    {"navgame.cli"},
]


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            out[_module_name(f)] = f
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The internal module an import of ``name`` loads (the longest known prefix), or None if external."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        cand = ".".join(parts[:i])
        if cand in MODULES:
            return cand
    return None


def _imports(mod: str) -> list[tuple[str, str, int]]:
    """(imported module, imported name or '', line) for every import statement anywhere in ``mod``."""
    tree = ast.parse(MODULES[mod].read_text())
    is_pkg = MODULES[mod].name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append((a.name, "", node.lineno))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = mod.split(".") if is_pkg else mod.split(".")[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join(pkg + ([base] if base else []))
            for a in node.names:
                out.append((base, a.name, node.lineno))
    return out


def _graph() -> dict[str, set[str]]:
    g: dict[str, set[str]] = {m: set() for m in MODULES}
    for mod in MODULES:
        for base, name, _ in _imports(mod):
            sub = f"{base}.{name}" if name else ""
            target = sub if sub in MODULES else _resolve(base)  # `from pkg import submodule` or a name
            if target is not None and target != mod:
                g[mod].add(target)
    return g


def _cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_the_checker_sees_the_package() -> None:
    assert {"navgame.sim.batch", "navgame.sim.kernel", "navgame.registry", "training.adversary"} <= set(
        MODULES
    )
    g = _graph()
    assert "navgame.sim.kernel" in g["navgame.sim.batch"]  # `from navgame.sim import kernel`
    assert "navgame.core.navfn_kernels" in g["navgame.sim.kernel"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle() -> None:
    cycles = _cycles(_graph())
    assert not cycles, f"import cycles (every import counted, lazy ones included): {cycles}"


def test_navgame_never_imports_its_plugins() -> None:
    bad = []
    for mod, path in MODULES.items():
        if not mod.startswith("navgame"):
            continue
        for base, _name, line in _imports(mod):
            if base.split(".")[0] in ("baselines", "training"):
                bad.append(f"{mod}:{line} imports {base}")
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                head = node.value.split(":")[0].split(".")[0]
                if head in ("baselines", "training") and (
                    "." in node.value.split(":")[0] or ":" in node.value
                ):
                    bad.append(f"{mod}:{node.lineno} names the module {node.value!r}")
    assert not bad, (
        "navgame must not import baselines or training (they register via entry points): " + "; ".join(bad)
    )


def test_no_private_names_across_modules() -> None:
    bad = []
    for mod, path in MODULES.items():
        for base, name, line in _imports(mod):
            target = _resolve(base)
            if target is not None and target != mod and name.startswith("_") and not name.startswith("__"):
                bad.append(f"{mod}:{line} imports {base}.{name}")
        aliases: dict[str, str] = {}
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                for a in node.names:
                    full = f"{node.module}.{a.name}"
                    if full in MODULES:
                        aliases[a.asname or a.name] = full
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in MODULES and a.asname:
                        aliases[a.asname] = a.name
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                target = aliases.get(node.value.id)
                if target and target != mod and node.attr.startswith("_") and not node.attr.startswith("__"):
                    bad.append(f"{mod}:{node.lineno} uses {target}.{node.attr}")
    assert not bad, "private names used across modules (give them a public name): " + "; ".join(bad)


def _layer(mod: str) -> int | None:
    for i, layer in enumerate(LAYERS):
        if any(mod == p or mod.startswith(p + ".") for p in layer):
            return i
    return None


@pytest.mark.parametrize("mod", sorted(m for m in MODULES if m.startswith("navgame.")))
def test_layers_point_down(mod: str) -> None:
    mine = _layer(mod)
    assert mine is not None, f"{mod} belongs to no layer of docs/ARCHITECTURE.md"
    up = sorted(t for t in _graph()[mod] if (lt := _layer(t)) is not None and lt > mine)
    assert not up, f"{mod} (layer {mine}) imports from layers above it: {up}"


def _function_local_imports(source: str) -> list[tuple[int, str]]:
    """(line, statement) of every ``import`` / ``from`` statement inside a function or method body."""
    out: list[tuple[int, str]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if in_function and isinstance(child, ast.Import | ast.ImportFrom):
                out.append((child.lineno, ast.unparse(child)))
            visit(
                child, in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            )

    visit(ast.parse(source), False)
    return out


MAX_FUNCTION_LOCAL_IMPORTS = 30
"""Function-local imports are for optional dependencies (ray, supersuit, pyrvo, ...) and the few imports a
module must not pay on import (pyplot's global backend, the PettingZoo env's renderer, SB3 in the registry's
``ppo`` adversary), each with a comment saying why; everything else is imported at the top of its module (the
``navgame`` command imports a command's module only when it runs it, so the top is cheap where it matters)."""


def test_function_local_imports_are_few() -> None:
    probe = "import a\n\ndef f():\n    import b\n    def g():\n        from c import d\n\nclass K:\n    import e\n"
    assert [s for _, s in _function_local_imports(probe)] == ["import b", "from c import d"]
    found = [
        (mod, line, stmt)
        for mod, path in sorted(MODULES.items())
        for line, stmt in _function_local_imports(path.read_text())
    ]
    assert len(found) <= MAX_FUNCTION_LOCAL_IMPORTS, (
        f"{len(found)} function-local imports (at most {MAX_FUNCTION_LOCAL_IMPORTS}): move them to the top of "
        "their module, unless an optional dependency needs them (then say so in a comment): "
        + "; ".join(f"{mod}:{line} {stmt}" for mod, line, stmt in found)
    )


# Module-level writes to the environment that are allowed, with why: (module, the variable it sets).
ENVIRON_AT_IMPORT = {
    # numba reads NUMBA_CACHE_DIR when it is imported, and navgame's kernels are cached per source digest (a
    # stale kernel otherwise survives an edit of an inlined module): it must be set before any navgame module
    # imports numba, for library users too (not only the CLI), and inherited by worker processes and Ray tasks;
    # a user's own NUMBA_CACHE_DIR wins.
    ("navgame", "NUMBA_CACHE_DIR"),
}


def _environ_writes_at_import(source: str) -> list[tuple[int, str]]:
    """(line, source) of each statement outside any function that writes ``os.environ`` (item assignment or
    deletion, ``setdefault`` / ``update`` / ``pop`` / ``clear``, ``os.putenv``)."""

    def is_environ(node: ast.AST) -> bool:
        return (isinstance(node, ast.Attribute) and node.attr == "environ") or (
            isinstance(node, ast.Name) and node.id == "environ"
        )

    out: list[tuple[int, str]] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                continue
            hit = False
            if isinstance(child, ast.Assign | ast.AugAssign | ast.AnnAssign | ast.Delete):
                targets = child.targets if isinstance(child, ast.Assign | ast.Delete) else [child.target]
                hit = any(isinstance(t, ast.Subscript) and is_environ(t.value) for t in targets)
            elif isinstance(child, ast.Call) and isinstance(child.func, ast.Attribute):
                f = child.func
                writes = f.attr in ("setdefault", "update", "pop", "clear", "__setitem__")
                hit = (writes and is_environ(f.value)) or f.attr in ("putenv", "unsetenv")
            if hit:
                out.append((child.lineno, ast.unparse(child)))
            visit(child)

    visit(ast.parse(source))
    return out


def test_no_environment_variable_is_set_at_import() -> None:
    probe = "import os\nos.environ.setdefault('X', '1')\nif True:\n    os.environ['Y'] = '2'\ndef f():\n    os.environ['Z'] = '3'\n"
    assert [line for line, _ in _environ_writes_at_import(probe)] == [2, 4]
    bad = []
    for mod, path in sorted(MODULES.items()):
        for line, src in _environ_writes_at_import(path.read_text()):
            if not any(mod == m and var in src for m, var in ENVIRON_AT_IMPORT):
                bad.append(f"{mod}:{line} {src}")
    assert not bad, (
        "os.environ is written when the module is imported; set it in an entry function (the CLI's "
        "prepare_process, a trainer's run, a script's main) instead: " + "; ".join(bad)
    )


def test_the_default_k_is_written_once():
    """navgame.sim.DEFAULT_K is the one default k: no option named ``k`` or ``*_k`` defaults to a literal."""
    found = []
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            pairs: list[tuple[str, ast.expr | None]] = []
            if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                pairs.append((node.target.id, node.value))
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                args = node.args.args[len(node.args.args) - len(node.args.defaults) :]
                pairs += [(a.arg, d) for a, d in zip(args, node.args.defaults)]
                pairs += [(a.arg, d) for a, d in zip(node.args.kwonlyargs, node.args.kw_defaults)]
            for arg, value in pairs:
                literal = isinstance(value, ast.Constant) and isinstance(value.value, int | float)
                if (arg == "k" or arg.endswith("_k")) and literal and value.value not in (0, 0.0):  # type: ignore[union-attr]
                    found.append(f"{name}:{node.lineno} {arg} = {value.value}")  # type: ignore[union-attr]
    assert found == [], f"write navgame.sim.DEFAULT_K instead of a literal default k: {found}"


def test_presets_are_data_not_subclasses() -> None:
    """A class whose body only sets other defaults than its base's is a parameter preset: it belongs in the
    registry as a :class:`navgame.registry.Preset` (a name and options), not in the class tree. Checked on the
    source: any subclass of a non-enum, non-tuple base whose body is only assignments (and a docstring)."""
    found = []
    for path in (ROOT / "navgame").rglob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if not isinstance(node, ast.ClassDef) or not node.bases:
                continue
            bases = {ast.unparse(b) for b in node.bases}
            if bases & {"IntEnum", "Enum", "NamedTuple"}:
                continue
            body = [
                b for b in node.body if not (isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant))
            ]
            # a class with its own law or name only (no field defaults) is a kind, not a preset
            fields = [b for b in body if isinstance(b, ast.AnnAssign)]
            if body and fields and all(isinstance(b, (ast.AnnAssign, ast.Assign)) for b in body):
                found.append(f"{path.relative_to(ROOT)}:{node.name}({', '.join(sorted(bases))})")
    assert not found, f"parameter presets written as subclasses (register a registry.Preset instead): {found}"


def test_modules_are_at_most_500_lines() -> None:
    """One job per module: none of the packages' modules grows past 500 lines (split it by job instead)."""
    long = {
        str(p.relative_to(ROOT)): n
        for pkg in ("navgame", "training", "baselines")
        for p in (ROOT / pkg).rglob("*.py")
        if (n := len(p.read_text().splitlines())) > 500
    }
    assert not long, f"modules over 500 lines (split them by job): {long}"


def test_names_that_moved_import_from_their_old_module_with_a_warning() -> None:
    """``navgame.compat.moved``: a moved name is served from its new module with a DeprecationWarning that
    names it; an unknown name is still an AttributeError."""
    import warnings

    import baselines.train_robot as old
    from baselines.robot_env import MixedAdversary
    from navgame.policies import learned
    from navgame.policies.adversaries import command_over_cap

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert old.MixedAdversary is MixedAdversary and learned.command_over_cap is command_over_cap
    assert [str(w.message).split(" moved")[0] for w in caught] == [
        "baselines.train_robot.MixedAdversary",
        "navgame.policies.learned.command_over_cap",
    ]
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        learned.nothing  # noqa: B018
