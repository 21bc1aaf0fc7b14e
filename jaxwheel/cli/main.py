"""The `jaxwheel` console command: one module per subcommand, each with `add_parser` and `run`.

Building the parser imports no JAX: a subcommand imports what it needs when it runs.
"""

import argparse
import os
import sys

from . import common, fit, plot, render, simulate, sweep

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
    # Before equinox is imported (the subcommands import it when they run): its runtime
    # checks become NaNs rather than host callbacks, which JAX's persistent compilation
    # cache cannot store. Inputs are validated before anything compiles, so no check fires.
    if "equinox" in sys.modules:
        common.EQX_CHECKS_CACHEABLE = os.environ.get("EQX_ON_ERROR") in ("nan", "off")
    else:
        os.environ.setdefault("EQX_ON_ERROR", "nan")
        common.EQX_CHECKS_CACHEABLE = os.environ["EQX_ON_ERROR"] in ("nan", "off")
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print(f"jaxwheel: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
