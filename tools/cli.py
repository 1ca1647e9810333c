"""Entry point of the ``alphanav`` command.

Each subcommand lives in its own module, imported only when that subcommand runs, so that ``alphanav echo``
does not pay for importing the simulator. A subcommand module defines ``configure(parser)`` to declare its
arguments and ``run(args) -> int`` to do its work.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: Subcommand name -> (module, one-line description).
COMMANDS: dict[str, tuple[str, str]] = {
    "run": (
        "alphanav.tools.daemon.main",
        "run the daemon: sources -> estimator -> Zenoh (built-in demo without a config)",
    ),
    "replay": ("alphanav.tools.replay", "run the pipeline on recorded CAN and MAVLink logs, deterministically"),
    "sim": ("alphanav.tools.sim.cli", "simulate a trajectory and its sensors; write logs and truth, or send live"),
    "echo": ("alphanav.tools.echo", "print navigation states received over Zenoh"),
    "bench": ("alphanav.tools.bench.main", "measure decode, estimator, end-to-end latency, replay speed and memory"),
    "paper": ("alphanav.tools.paper.main", "reproduce the paper's results from the running estimator"),
    "check-config": ("alphanav.tools.daemon.check", "validate a configuration file and exit"),
    "vcan-vm": ("alphanav.tools.vcan_vm", "run a command inside a small VM that has a real vcan0"),
}


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="alphanav",
        description="alphanav: angular-accelerometer-aided INS sensor daemon.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="commands:\n" + "\n".join(f"  {name:<13} {desc}" for name, (_, desc) in COMMANDS.items()),
    )
    parser.add_argument("command", choices=sorted(COMMANDS), metavar="COMMAND", help="one of the commands below")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``alphanav COMMAND ...``; returns the process exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        _build_parser().print_help()
        return 0 if args else 2
    name = args[0]
    if name not in COMMANDS:
        _build_parser().parse_args(args[:1])  # prints the usage error and exits 2
        return 2
    module_name, desc = COMMANDS[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            print(
                f"alphanav: the '{name}' command is not part of this build ({module_name} is missing)", file=sys.stderr
            )
            return 2
        raise
    sub = argparse.ArgumentParser(prog=f"alphanav {name}", description=desc)
    module.configure(sub)
    ns = sub.parse_args(args[1:])
    result: int = module.run(ns)
    return result


if __name__ == "__main__":
    raise SystemExit(main())
