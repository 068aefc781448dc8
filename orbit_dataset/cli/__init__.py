"""The ``orbit`` command line.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser and sets ``func``; ``func(args)``
calls the library, prints, and returns the exit code. Heavy imports happen inside
``func`` so that ``orbit --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from orbit_dataset import __version__
from orbit_dataset.errors import OrbitError

#: Subcommand modules, in the order ``orbit --help`` lists them.
SUBCOMMANDS = ["build", "status", "verify", "export", "eval", "release", "view", "show", "rotations", "metrics", "baseline",
               "annotate"]

EPILOG = """\
Conventions: poses are world_from_camera (OpenCV axes: x right, y down, z forward),
metres, degrees; see `python -c "import orbit_dataset; print(orbit_dataset.CONVENTIONS)"`.
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="orbit",
        description="Rebuild, inspect, load and score the ORBIT camera-pose benchmark.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"orbit-dataset {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        rc = int(args.func(args) or 0)
        sys.stdout.flush()  # here, not at exit: a closed pipe is then caught below
        return rc
    except OrbitError as exc:
        print(f"orbit {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"orbit {args.command}: interrupted (re-run the same command to resume)", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `orbit status DIR | head`: the reader left; not an error of ours

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
