"""The ``humandiffusion`` command line: parses arguments and dispatches to ``mission.commands``.

Exit codes (everywhere): 0 success, 1 mission failed or aborted safely, 2 bad input or usage,
3 the vehicle link failed.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import Sequence

from common.errors import InputError
from flight.errors import LinkError

EXIT_OK = 0
EXIT_MISSION_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_LINK_FAILED = 3

# Sub-command modules under mission/commands/, in the order ``--help`` lists them.
COMMAND_MODULES = [
    "validate", "show", "dry_run", "launch",
    "sitl", "sitl_params",
    "dataset",
    "train",
    "evaluate",
    "plan",
    "inspect",
    "campaign",
    "scenario",
    "train_detector",
    "evaluate_detector",
]


class _Parser(argparse.ArgumentParser):
    """argparse prints usage and exits 2 on bad arguments; keep that to one line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        one_line = " ".join(message.splitlines())  # arguments may carry their own line breaks
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {one_line}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="humandiffusion",
                     description="Fly, dry-run and inspect search-and-rescue handover missions.")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for module_name in COMMAND_MODULES:
        module = importlib.import_module(f"mission.commands.{module_name}")
        command = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        return int(args.run(args))
    except InputError as error:
        print(f"humandiffusion {args.command}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except LinkError as error:
        print(f"humandiffusion {args.command}: vehicle link failed: {error}", file=sys.stderr)
        return EXIT_LINK_FAILED
    except KeyboardInterrupt:
        return EXIT_MISSION_FAILED


if __name__ == "__main__":
    sys.exit(main())
