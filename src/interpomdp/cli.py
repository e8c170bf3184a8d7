"""The ``interpomdp`` command line. Command groups live in :mod:`interpomdp.commands`."""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from interpomdp import __version__
from interpomdp.commands import COMMANDS
from interpomdp.errors import InterPOMDPError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="interpomdp",
        description="Multi-object search in unknown multi-room houses with Inter-POMDP.",
    )
    parser.add_argument("--version", action="version", version=f"interpomdp {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"interpomdp.commands.{name}").register(sub)
    _tidy_help(parser)
    return parser


def _tidy_help(parser: argparse.ArgumentParser) -> None:
    """Help for a terminal: descriptions (often a module's docstring) without reStructuredText
    literals, and every option's help ending with its default where it has one and does not say so."""
    if parser.description:
        parser.description = parser.description.replace("``", "")
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _tidy_help(child)
            continue
        if action.help:
            action.help = action.help.replace("``", "")
        default = action.default
        if not action.option_strings or default is None or default is False or \
                default == argparse.SUPPRESS or \
                "default" in (action.help or ""):
            continue
        if isinstance(default, (list, tuple)) and not default:
            continue
        action.help = f"{action.help} (default: %(default)s)" if action.help else "default: %(default)s"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    # ROS 2's own arguments (parameters, remappings, namespace) go to rclpy untouched
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    args = parser.parse_args(argv[:cut])
    args.ros_args = argv[cut:]
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except InterPOMDPError as exc:
        print(f"interpomdp: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interpomdp: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output went away (``... | head``)
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
