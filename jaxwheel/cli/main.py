"""The `jaxwheel` console command: one module per subcommand, each with `add_parser` and `run`.

Building the parser imports no JAX: a subcommand imports what it needs when it runs.

Exit status: 0 done, 1 a result that is not complete (a sweep with a failed chunk), 2 bad input
(`jaxwheel: error: ...`, a conflicting XLA_FLAGS included), 3 a solve that ended early, 130 interrupted
(Ctrl-C: one line, `jaxwheel: interrupted`); docs/cli.md has the table by subcommand. Every subcommand runs inside `common.console_warnings`, the one door for
Python warnings.
"""

import argparse
import os
import signal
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
    for parser in sub.choices.values():
        common.add_quiet_option(parser)
    return p


INTERRUPTED = 130
"""The exit status after Ctrl-C (128 + SIGINT), as shells report it."""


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
    if argv is None:  # the process's own command line
        sys.unraisablehook = _redeliver_interrupt
    try:
        with common.console_warnings():
            rc = args.func(args)
    except ValueError as e:
        print(f"jaxwheel: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        rc = INTERRUPTED
    if rc != INTERRUPTED:
        return rc
    if argv is None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C does not interrupt the way out
    print("jaxwheel: interrupted", file=sys.stderr, flush=True)
    if argv is None:  # the process's own command line (not a call from Python)
        # Leave without finalising the interpreter: a compilation that Ctrl-C interrupted
        # goes on in XLA's threads, and when one of them re-enters a finalising interpreter
        # the process dies (SIGSEGV, or SIGABRT with "terminate called after throwing an
        # instance of ''" / "FATAL: exception not rethrown" from the thread's forced
        # unwind). Everything that must reach the disk already has: outputs are renamed
        # into place only when complete, and a sweep waits for the chunks being written.
        sys.stdout.flush()
        os._exit(INTERRUPTED)
    return rc


def _redeliver_interrupt(unraisable, _default=sys.unraisablehook):
    """Ctrl-C that landed where Python ignores exceptions (a garbage-collector callback such as
    JAX's, a __del__) is delivered again to the main thread instead of being printed as
    "Exception ignored ... KeyboardInterrupt" and lost, which let the command run on to the end."""
    if issubclass(unraisable.exc_type, KeyboardInterrupt):
        import threading

        # a real SIGINT to the main thread (it wakes a sleep or a wait, as Ctrl-C does), sent
        # from another thread a moment later: raised in here it would be ignored again (and
        # if it lands in such a place again, this hook runs again)
        main = threading.main_thread().ident
        threading.Timer(0.05, signal.pthread_kill, (main, signal.SIGINT)).start()
        return
    _default(unraisable)


if __name__ == "__main__":
    sys.exit(main())
