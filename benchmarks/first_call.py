"""What the first `simulate` of a process is made of (issue 32, part 4).

    python benchmarks/first_call.py [--thunk] [--runs N]

Each run is a fresh child process (no compilation cache): it imports jaxwheel, runs the legacy runtime's
self-check on its own, then times the first `simulate` of the 2 s sliding launch (201 times), split by
jax.monitoring's events into tracing (jaxpr; nested traces counted in each enclosing one too), lowering
(MLIR) and XLA compilation, for

- the solve's loop of the default adjoint (`RecursiveCheckpointAdjoint`: diffrax's checkpointed while
  loop, whose bodies it traces several times) and diffrax's plain while loop (`adjoint=ForwardMode()`),
  which a solve of concrete inputs could take since nothing differentiates it (measured: no gain, so
  `simulate` keeps the default);
- every output, or only x and w_roll (`outputs=`: the observables' program then holds those alone).

Prints one row per variant and run, with the machine's load.
"""

import argparse
import json
import os
import subprocess
import sys

CHILD = r"""
import json, os, sys, time
loop, outputs = sys.argv[1], sys.argv[2]
from jaxwheel.runtime import use_fast_cpu_runtime
if os.environ.get("FIRST_CALL_THUNK") != "1":
    use_fast_cpu_runtime()
import jax
jax.config.update("jax_enable_x64", True)
import diffrax, numpy as np
import jax.monitoring as mon
import jaxwheel as jw
from jaxwheel.selfcheck import self_check
adjoint = diffrax.ForwardMode() if loop == "plain" else diffrax.RecursiveCheckpointAdjoint()
phase = ["imports"]
spent = {}
def note(name, secs, **kw):
    key = (phase[0], name.rsplit("/", 1)[-1])
    spent[key] = spent.get(key, 0.0) + secs
mon.register_event_duration_secs_listener(note)
wheel = jw.SlippingWheel(jw.SlipWheelJoint(), jw.WheelBody(m=2.0))
s0 = jw.initial_state(wheel, vx=5.0)
ts = np.linspace(0.0, 2.0, 201)
phase[0] = "self_check"
t = time.perf_counter(); self_check(); check = time.perf_counter() - t
phase[0] = "simulate"
outs = None if outputs == "all" else tuple(outputs.split(","))
t = time.perf_counter()
tr = jw.simulate(wheel, s0, ts, outputs=outs, adjoint=adjoint)
jax.block_until_ready(tr.status)
first = time.perf_counter() - t
get = lambda p, k: spent.get((p, k), 0.0)
print(json.dumps(dict(
    runtime=jw.cpu_runtime(), check=check, first=first, load=os.getloadavg()[0],
    trace=get("simulate", "jaxpr_trace_duration"), lower=get("simulate", "jaxpr_to_mlir_module_duration"),
    xla=get("simulate", "backend_compile_duration"), steps=int(tr.num_steps),
)))
"""


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=2)
    p.add_argument("--thunk", action="store_true", help="the children run on the thunk runtime")
    p.add_argument("--outputs", default="all;x,w_roll", help="the outputs variants, ';'-separated (default both)")
    args = p.parse_args()
    env = dict(os.environ, FIRST_CALL_THUNK="1" if args.thunk else "0")
    print("| loop, outputs | runtime | self-check [s] | first simulate [s] | tracing / lowering / XLA [s] | load |")
    print("|---|---|---|---|---|---|")
    for run in range(args.runs):
        for loop in ("plain", "checkpointed"):
            for outputs in args.outputs.split(";"):
                done = subprocess.run(
                    [sys.executable, "-c", CHILD, loop, outputs], capture_output=True, text=True, env=env
                )
                if done.returncode:
                    sys.exit(done.stderr)
                r = json.loads(done.stdout.strip().splitlines()[-1])
                print(
                    f"| {loop}, {outputs} | {r['runtime']} | {r['check']:.2f} | {r['first']:.2f} | "
                    f"{r['trace']:.2f} / {r['lower']:.2f} / {r['xla']:.2f} | {r['load']:.1f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
