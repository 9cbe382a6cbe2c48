"""Command line: ``mcdpr <command> ...``. Exit codes: 0 success, 1 no feasible plan, 2 invalid input."""

from __future__ import annotations

import argparse
import sys

from . import __version__
from .errors import InputError, PlanningFailed

EXIT_OK, EXIT_INFEASIBLE, EXIT_INVALID = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: exit 2 with a one-line message
        self.print_usage(sys.stderr)
        self.exit(EXIT_INVALID, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mcdpr", description="Path planning for Mobile Cable-Driven Parallel Robots (MoPICK).")
    p.add_argument("--version", action="version", version=f"mcdpr {__version__}")
    p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    try:
        return args.func(args)
    except InputError as exc:
        print(f"mcdpr: error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except PlanningFailed as exc:
        print(f"mcdpr: no feasible plan: {exc}", file=sys.stderr)
        return EXIT_INFEASIBLE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
