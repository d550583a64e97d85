"""The shape every seaskin console script shares.

Each script is a set of subcommands, one module each in its ``commands`` package. A
command module defines::

    NAME = "replay"                  # the subcommand (default: module name, _ → -)
    HELP = "one line for --help"
    def add_arguments(parser: argparse.ArgumentParser) -> None: ...
    def run(args: argparse.Namespace) -> int: ...

Command modules keep heavy imports (onnxruntime, zenoh, pymavlink, torch) inside
``run`` so that ``--help`` stays fast and never needs them. Logging is configured here
and only here. A :class:`SeaskinError` prints as one line ``error: …`` with exit code 2;
Ctrl-C exits 130. Tracebacks are for bugs only (``--debug`` shows them for everything).
Console scripts end through :func:`exit_process`.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import importlib
import logging
import os
import pkgutil
import sys
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import NoReturn

from .core.errors import SeaskinError

log = logging.getLogger("seaskin")


def _commands(package: str) -> list[ModuleType]:
    pkg = importlib.import_module(package)
    mods = []
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{package}.{info.name}")
        if hasattr(mod, "run") and hasattr(mod, "add_arguments"):
            mods.append(mod)
    return mods


def build_parser(prog: str, description: str, package: str,
                 version: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("--version", action="version", version=f"{prog} {version}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-vv for debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    parser.add_argument("--debug", action="store_true", help="show tracebacks for all errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in _commands(package):
        name = getattr(mod, "NAME", mod.__name__.rsplit(".", 1)[-1].replace("_", "-"))
        helptext = getattr(mod, "HELP", (mod.__doc__ or "").strip().splitlines()[0]
                           if mod.__doc__ else "")
        p = sub.add_parser(name, help=helptext, description=mod.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def setup_logging(verbose: int, quiet: bool) -> None:
    level = logging.WARNING if quiet else (logging.INFO if verbose < 2 else logging.DEBUG)
    logging.basicConfig(level=level, stream=sys.stderr,
                        format="%(asctime)s %(levelname)-7s %(name)s: %(message)s",
                        datefmt="%H:%M:%S")


def run_cli(prog: str, description: str, package: str, version: str,
            argv: Sequence[str] | None = None) -> int:
    parser = build_parser(prog, description, package, version)
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    setup_logging(args.verbose, args.quiet)
    try:
        return int(args._run(args) or 0)
    except SeaskinError as exc:
        if args.debug:
            raise
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


def exit_process(code: int) -> NoReturn:
    """End a console script with ``code``.

    A process that used Zenoh skips the interpreter's finalization: by then the command
    has closed its sessions and files, and the exit handlers (logging's flush among
    them) are run here first. Zenoh's Rust threads may still enter Python while it
    finalizes (a callback in flight, a callback object dropped after ``close``). Such a
    thread is stopped by ``pthread_exit``, whose forced unwind Rust's ``catch_unwind``
    swallows: glibc aborts ("FATAL: exception not rethrown", exit −6, once in ~15 demo
    shutdowns), or finalization waits for the thread forever.
    """
    if "zenoh" not in sys.modules:
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def console(main: Callable[[], int]) -> Callable[[], NoReturn]:
    """A console-script entry point: ``main()``, then :func:`exit_process`."""
    def entry() -> NoReturn:
        exit_process(main())
    return entry
