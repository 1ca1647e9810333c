"""Entry point of the ``alphanav`` command.

Each subcommand lives in its own module, imported only when that subcommand runs, so that ``alphanav echo``
does not pay for importing the simulator. A subcommand module defines ``configure(parser)`` to declare its
arguments and ``run(args) -> int`` to do its work; its top level imports only what ``configure`` needs (the
standard library and light modules), and ``run`` imports the rest, so that ``--help`` answers at once.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from collections.abc import Sequence

#: Subcommand name -> (module, one-line description).
COMMANDS: dict[str, tuple[str, str]] = {
    "run": (
        "alphanav.tools.daemon.main",
        "run the daemon: sources -> estimator -> Zenoh (built-in demo without a config)",
    ),
    "replay": ("alphanav.tools.replay", "run the pipeline on recorded CAN and MAVLink logs, deterministically"),
    "sim": ("alphanav.tools.sim_cli", "simulate a trajectory and its sensors; write logs and truth, or send live"),
    "echo": ("alphanav.tools.echo", "print navigation states received over Zenoh"),
    "bench": ("alphanav.tools.bench.main", "measure decode, estimator, end-to-end latency, replay speed and memory"),
    "paper": ("alphanav.tools.paper.main", "reproduce the paper's results from the running estimator"),
    "check-config": ("alphanav.tools.daemon.check", "validate a configuration file and exit"),
    "vcan-vm": ("alphanav.tools.vcan_vm", "run a command inside a small VM that has a real vcan0 (a clone only)"),
}

#: Top-level module of an optional dependency -> the extra of pyproject.toml that installs it.
EXTRAS: dict[str, str] = {"matplotlib": "paper"}

#: Modules of the repository that the wheel leaves out (setup.py, DEV_MODULES): they run from a clone only.
DEV_MODULES = frozenset({"alphanav.tools.vcan_vm", "alphanav.tools.check", "alphanav.tools.mavgen_dialect"})

#: Exit status when a command cannot run because a module is missing (as for a usage error).
MISSING_STATUS = 2


def terminal_text(text: str | None) -> str | None:
    """A docstring made readable on a terminal: no reStructuredText markup.

    ``Examples::`` becomes ``Examples:``, a paragraph that is only ``::`` goes, double backticks and roles
    (``:mod:`x```, ``:class:`.X```, ``:data:`X```) leave the bare name.
    """
    if text is None:
        return None
    out = re.sub(r"^[ \t]*::[ \t]*\n(?:[ \t]*\n)?", "", text, flags=re.MULTILINE)
    out = re.sub(r"::[ \t]*$", ":", out, flags=re.MULTILINE)
    out = re.sub(r":[a-z]+:`~?\.?([^`]+)`", r"\1", out)
    return out.replace("``", "")


def missing_module_message(command: str, name: str) -> str:
    """What to do when ``command`` finds the module ``name`` (dotted, as ModuleNotFoundError names it) missing."""
    top = name.split(".", maxsplit=1)[0]
    if top in EXTRAS:
        extra = EXTRAS[top]
        return (
            f"alphanav {command}: needs {top}, which the extra [{extra}] installs: "
            f"pip install 'alphanav[{extra}]' (in a clone: pip install -e '.[{extra}]')"
        )
    if any(name == m or m.startswith(name + ".") for m in DEV_MODULES):
        return (
            f"alphanav {command}: a development command, not part of the installed package ({name}): "
            f"run it from a clone of the repository (pip install -e '.[dev]' there)"
        )
    return (
        f"alphanav {command}: the Python module {name} is missing: this installation of alphanav is incomplete "
        f"(pip install --force-reinstall alphanav)"
    )


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="alphanav",
        description="alphanav: angular-accelerometer-aided INS sensor daemon.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="commands:\n"
        + "\n".join(f"  {name:<13} {desc}" for name, (_, desc) in COMMANDS.items())
        + "\n\n'alphanav COMMAND --help' gives the options of a command.",
    )
    parser.add_argument("command", choices=sorted(COMMANDS), metavar="COMMAND", help="one of the commands below")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    return parser


def _clean_help(parser: argparse.ArgumentParser) -> None:
    """Strip markup from the texts a command's module gave its parser (description, epilog, groups, options)."""
    parser.description = terminal_text(parser.description)
    parser.epilog = terminal_text(parser.epilog)
    for group in parser._action_groups:
        group.description = terminal_text(group.description)
    for action in parser._actions:
        if action.help and action.help is not argparse.SUPPRESS:
            action.help = terminal_text(action.help)


def _version() -> str:
    from alphanav import __version__

    return __version__


#: Exit status when stdout was closed by its reader (``alphanav check-config x.toml | head -1``): 128 + SIGPIPE,
#: what a command killed by SIGPIPE reports to the shell.
BROKEN_PIPE_STATUS = 141


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``alphanav COMMAND ...``; returns the process exit status.

    A reader that closes stdout early (``| head``) ends the command quietly with :data:`BROKEN_PIPE_STATUS`,
    never a traceback, whichever command was writing.
    """
    try:
        status = _main(argv)
        sys.stdout.flush()  # the last lines: a closed pipe shows here, not in the interpreter's final flush
    except BrokenPipeError:
        # Python's recipe: point stdout at /dev/null so that the interpreter's final flush does not fail again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return BROKEN_PIPE_STATUS
    return status


def _main(argv: Sequence[str] | None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        _build_parser().print_help()
        return 0 if args else 2
    if args[0] in ("--version", "-V"):
        print(f"alphanav {_version()}")
        return 0
    name = args[0]
    if name not in COMMANDS:
        _build_parser().parse_args(args[:1])  # prints the usage error and exits 2
        return 2
    module_name, desc = COMMANDS[name]
    try:
        module = importlib.import_module(module_name)
        sub = argparse.ArgumentParser(prog=f"alphanav {name}", description=desc)
        module.configure(sub)
        _clean_help(sub)
        ns = sub.parse_args(args[1:])
        result: int = module.run(ns)
    except ModuleNotFoundError as exc:
        if not exc.name:
            raise
        print(missing_module_message(name, exc.name), file=sys.stderr)
        return MISSING_STATUS
    return result


if __name__ == "__main__":
    raise SystemExit(main())
