"""The `jaxwheel` console command: one module per subcommand, each with `add_parser` and `run`.

Building the parser imports no JAX: a subcommand imports what it needs when it runs.
"""

import argparse
import sys

from . import fit, plot, render, simulate, sweep

COMMANDS = (simulate, plot, render, sweep, fit)


def build_parser():
    p = argparse.ArgumentParser(
        prog="jaxwheel",
        description="Wheels with slip-dependent friction (Multibody.jl's SlipWheelJoint) in JAX.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print(f"jaxwheel: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
