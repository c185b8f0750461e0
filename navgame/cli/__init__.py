"""The ``navgame`` command: one small module per subcommand, imported only when it is dispatched.

Each subcommand is a :class:`Command` (its help line, ``add_arguments(parser)`` and ``run(args) -> int``).
The built-in ones live in this package (``navgame.cli.bench`` ...); installed packages add theirs through the
``navgame.commands`` entry-point group (``training`` adds ``train-adversary``, ``baselines`` ``train-robot``),
naming a :class:`LazyCommand`: the help line and where the :class:`Command` is, in a module that imports
nothing heavy (``training/commands.py``). So ``navgame --help`` imports no command module at all, and
``navgame COMMAND ...`` imports that command's module only, when its arguments are parsed (a trainer's module
imports torch and Stable-Baselines3 at its top; the benchmark's does not).

Every user mistake or fault ends in one line on stderr naming the problem and the fix, never a traceback:
``ValueError`` / ``TypeError`` (bad input), ``FileNotFoundError`` and other ``OSError`` (paths), and Ctrl-C
(``KeyboardInterrupt``, and SIGTERM, which raises it: what was kept and how to resume, as the command reports
it).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import navgame
from navgame import provenance, registry
from navgame.bench.files import check_writable
from navgame.jit import NUMBA_NOTICE as NUMBA_NOTICE  # re-exported: the notice the command prints
from navgame.jit import compile_notice

__all__ = [
    "Command",
    "LazyCommand",
    "VERSION",
    "main",
    "build_parser",
    "prepare_process",
    "show_progress",
    "numba_compile_notice",
    "check_output_file",
    "sigterm_interrupts",
]


@dataclass(frozen=True)
class Command:
    """A ``navgame`` subcommand."""

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    interrupted: str = "interrupted; nothing was lost that the command had finished"
    """What to say on Ctrl-C (a command that resumes says how; a ``KeyboardInterrupt`` raised with a message,
    e.g. the checkpoint a trainer kept and the command that resumes it, is printed instead)."""
    simulates: bool = False
    """The command runs numba kernels: :func:`numba_compile_notice` says so before a first compile."""


@dataclass(frozen=True)
class LazyCommand:
    """A command known by its help line and where its :class:`Command` is, imported only when it is parsed.

    What a package's ``navgame.commands`` entry point should name: ``train-robot =
    "baselines.commands:TRAIN_ROBOT"``, a module that defines ``TRAIN_ROBOT = LazyCommand("train the PPO
    robot ...", "baselines.train_robot:COMMAND")`` and imports nothing else, so that ``navgame --help`` lists
    the command without importing the trainer (an entry point naming a :class:`Command` itself still works;
    its module is then imported to list it).
    """

    help: str
    target: str
    """``"package.module:ATTR"``, the :class:`Command`."""

    def load(self) -> Command:
        """The :class:`Command` (imports its module)."""
        cmd = registry.resolve("command", self.target)
        if not isinstance(cmd, Command):
            raise registry.RegistryError(f"{self.target!r} is not a navgame.cli.Command")
        return cmd


VERSION = f"navgame {navgame.__version__} (benchmark {provenance.BENCHMARK_VERSION})"
"""What ``navgame --version`` prints: the package version and the benchmark definition's
(:data:`navgame.provenance.BENCHMARK_VERSION`; results of different ones are not comparable)."""

_BUILTIN = {
    "bench": (
        "navgame.cli.bench:COMMAND",
        "run the benchmark sweep: capture-failure threshold vs speed ratio (main job)",
    ),
    "plot": ("navgame.cli.plot:COMMAND", "redraw a benchmark's plots and report from its CSVs"),
    "certify": (
        "navgame.cli.certify:COMMAND",
        "tuning certificate of a world: Tables 1-2 bounds, provable and empirical k",
    ),
    "render": (
        "navgame.cli.render:COMMAND",
        "draw a scenario run: snapshot grid (Figs. 3-5), animation, phi(t) (Fig. 7)",
    ),
    "figures": (
        "navgame.cli.figures:COMMAND",
        "regenerate the paper's figures (3-7, phi contours) and benchmark figures into a directory",
    ),
    "list": (
        "navgame.cli.listing:COMMAND",
        "list scenarios, adversaries, controllers or target motions with their options",
    ),
    "scenarios": ("navgame.cli.listing:SCENARIOS", "list the scenarios with what each shows"),
    "reproduce": (
        "navgame.cli.reproduce:COMMAND",
        "rerun a sample of a finished sweep's chunks (e.g. results/redteam) and compare them row by row",
    ),
    "evaluate": (
        "navgame.cli.evaluate:COMMAND",
        "one robot or adversary against a suite's opponents (default: the red team), beside its references",
    ),
}
for _name, (_target, _help) in _BUILTIN.items():
    registry.register("command", _name, _target, doc=_help, source="navgame")


def prepare_process() -> None:
    """Settings every navgame process wants: one BLAS thread (small MLPs), and plug-in modules importable from
    the current directory here and in worker processes (spawned pools and Ray workers inherit ``PYTHONPATH``)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    cwd = os.getcwd()
    if cwd not in sys.path:
        sys.path.insert(0, cwd)
    parts = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    if cwd not in parts:
        os.environ["PYTHONPATH"] = os.pathsep.join([cwd, *parts])


def numba_compile_notice(simulates: bool, file: Any = None) -> bool:
    """Print :data:`NUMBA_NOTICE` on stderr when a command ``simulates`` (:attr:`Command.simulates`) and
    numba's cache directory (navgame's :func:`~navgame.provenance.numba_cache_dir`, or the user's
    ``NUMBA_CACHE_DIR``) holds no compiled step kernel yet (:func:`navgame.jit.kernels_cached`); returns
    whether it did."""
    return simulates and compile_notice(file or sys.stderr, once=False)  # navgame.jit


def show_progress(args: argparse.Namespace) -> bool:
    """Whether a long command shows its progress bar: stderr is a terminal and ``--no-progress`` is not given."""
    return not getattr(args, "no_progress", False) and sys.stderr.isatty()


def check_output_file(path: str | Path | None, option: str) -> None:
    """A ``ValueError`` naming ``option`` now, before any work, if the file ``path`` could not be written
    (its directory is not one, or not writable); nothing is left behind (:func:`navgame.bench.files.check_writable`)."""
    if path is None or str(path) == "-":
        return
    try:
        check_writable(Path(path).parent)
    except OSError as exc:
        why = f"{exc.filename} is not a directory" if isinstance(exc, NotADirectoryError) else exc.strerror
        raise ValueError(
            f"{option} {str(path)!r}: cannot write there ({why or exc}); choose a writable path"
        ) from None


def _load(name: str) -> Command:
    cmd = registry.resolve("command", name)
    if isinstance(cmd, LazyCommand):
        return cmd.load()
    if not isinstance(cmd, Command):
        raise registry.RegistryError(f"command {name!r} is not a navgame.cli.Command")
    return cmd


def _help_of(entry: registry.Entry) -> str:
    """A command's help line without importing the command (a :class:`LazyCommand`'s, or its registered
    doc); only an entry point that names a :class:`Command` itself is imported for it."""
    if entry.doc:
        return entry.doc
    try:
        cmd = entry.load()
        if isinstance(cmd, LazyCommand | Command):
            return cmd.help
        raise registry.RegistryError(f"command {entry.name!r} is not a navgame.cli.Command")
    except Exception as exc:  # noqa: BLE001 - a broken optional command must not take the others down
        return f"(unavailable: {exc})"


class _CommandParser(argparse.ArgumentParser):
    """A subcommand's parser: the command's arguments are added (its module imported) when it parses."""

    def __init__(self, *args: Any, command: str = "", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._navgame_command = command
        self._loaded = not command

    def load(self) -> None:
        """Import the command and add its arguments (once); a command that fails to import records why."""
        if self._loaded:
            return
        self._loaded = True
        try:
            cmd = _load(self._navgame_command)
        except Exception as exc:  # noqa: BLE001 - a broken optional command says why, in one line
            self.set_defaults(_import_error=str(exc))
            return
        cmd.add_arguments(self)
        self.set_defaults(_command=cmd)

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        self.load()
        return super().parse_known_args(args, namespace)

    def format_help(self) -> str:
        self.load()
        return super().format_help()


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser. Every command is listed by its help line alone; a command's module is imported,
    and its arguments are added, when its command line is parsed (or, with ``only``, now)."""
    parser = argparse.ArgumentParser(
        prog="navgame",
        description="navgame: red-team the provably safe navigation-function robot with adversarial "
        "obstacles. Start with `navgame bench --quick`; `navgame COMMAND --help` explains each command.",
    )
    parser.add_argument("--version", action="version", version=VERSION)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_CommandParser)
    for entry in registry.entries("command"):
        help_ = _help_of(entry)
        sp = sub.add_parser(entry.name, help=help_, description=help_, command=entry.name)
        if entry.name == only:
            sp.load()
    return parser


@contextlib.contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """SIGTERM (``kill``, a scheduler's pre-emption) raises ``KeyboardInterrupt`` while the block runs, as Ctrl-C
    does, so a long command keeps and records what it finished and says how to resume (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_term(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``navgame`` console script."""
    prepare_process()
    argv = sys.argv[1:] if argv is None else list(argv)
    only = argv[0] if argv and not argv[0].startswith("-") and argv[0] in registry.names("command") else None
    if only is not None:
        try:
            _load(only)
        except Exception as exc:  # noqa: BLE001 - a broken optional command says why, in one line
            print(f"navgame {only}: unavailable ({exc})", file=sys.stderr)
            return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    if getattr(args, "_import_error", None):
        print(f"navgame {args.command}: unavailable ({args._import_error})", file=sys.stderr)
        return 2
    cmd = args._command
    try:
        numba_compile_notice(cmd.simulates)
        with sigterm_interrupts():
            return int(cmd.run(args) or 0)
    except KeyboardInterrupt as exc:
        said = exc.args[0] if exc.args and isinstance(exc.args[0], str) else cmd.interrupted
        print(f"navgame {args.command}: {said}", file=sys.stderr)
        return 130
    except (ValueError, TypeError, FileNotFoundError) as exc:
        print(f"navgame {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(
            f"navgame {args.command}: error: cannot write or read{where}: {exc.strerror or exc}; choose a "
            "writable path (check --out) and run again",
            file=sys.stderr,
        )
        return 2
