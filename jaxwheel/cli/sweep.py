"""`jaxwheel sweep`: a parameter sweep into a zarr store (local, Dask, shards, merge)."""

import argparse
import dataclasses
import os
from pathlib import Path

from ..config import schema
from .common import (
    Stages,
    add_cache_options,
    add_set_option,
    check_outputs,
    check_xla_flags,
    choose_runtime,
    description_lines,
    normal,
    overrides_of,
    setup_jax,
    xla_device_count,
)

HELP = """\
Run a parameter sweep from a TOML file: the base wheel ([joint], [body], [world],
[initial], [time], [solver] as for `simulate`) or car (a vehicle config's sections:
[vehicle], [tire], [road], [brake], ...), the swept parameters
([sweep.parameters]: values, linspace, logspace, geomspace, arange grids;
uniform, loguniform, normal, integers random draws with [sweep] samples, seed;
[sweep.table] explicit cases) and the outputs ([output] directory, name,
metrics, trajectories; the old spelling [outputs] is read, with a warning). Results go to a zarr store written chunk by chunk;
an interrupted sweep continues with --resume. docs/cli.md describes every
section, with an example of each.
Examples: jaxwheel sweep configs/sweep_small.toml        (50 cases: a first sweep)
          jaxwheel sweep configs/sweep_braking.toml
          jaxwheel sweep configs/sweep_car_braking.toml
          jaxwheel sweep configs/sweep_small.toml --set sweep.samples=20 --set output.name=small20
Exit status: 0 complete, 1 not complete (a chunk failed: --resume continues it), 2 bad input,
130 interrupted (--resume continues it).
"""


def add_parser(sub):
    sw = sub.add_parser(
        "sweep",
        help="run a parameter sweep from a TOML file into a zarr store",
        description=HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sw.add_argument("config", nargs="?", help="sweep TOML, e.g. configs/sweep_braking.toml")
    sw.add_argument(
        "--list-parameters",
        action="store_true",
        help="list every sweepable parameter with its unit and range, and exit",
    )
    sw.add_argument("--resume", action="store_true", help="continue an interrupted sweep (keeps completed chunks)")
    sw.add_argument("--overwrite", action="store_true", help="replace an existing store")
    add_set_option(sw)
    sw.add_argument("--output-dir", help="write the store here instead of [output] directory")
    sw.add_argument("--devices", type=int, metavar="N", help="XLA CPU devices, one thread each (default: all cores)")
    sw.add_argument(
        "--chunk-size", type=int, metavar="N", help="override [sweep] chunk_size (cases written to the store at a time)"
    )
    sw.add_argument(
        "--batch-size",
        type=int,
        metavar="N",
        help="override [sweep] batch_size (cases solved at a time; "
        "must divide the chunk size; default: the config's, or the largest that divides --chunk-size)",
    )
    sw.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler, e.g. tcp://host:8786: chunks become tasks "
        "on its workers, which write to the same store (a shared file system)",
    )
    sw.add_argument(
        "--shard",
        metavar="I/N",
        help="do only shard I of N (chunks I, I+N, ...) into its own store, e.g. a SLURM array task; then --merge N",
    )
    sw.add_argument("--merge", type=int, metavar="N", help="combine the N finished shard stores into the final store")
    sw.add_argument("--clean-shards", action="store_true", help="with --merge: remove the shard stores once merged")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cache_options(sw)
    sw.set_defaults(func=run)


def _parse_shard(text):
    i, sep, n = (text or "").partition("/")
    try:
        i, n = int(i), int(n)
    except ValueError:
        raise ValueError(f"--shard {text!r}: expected i/N, e.g. 0/4") from None
    if not (sep and 0 <= i < n):
        raise ValueError(f"--shard {text!r}: expected i/N with 0 <= i < N")
    return i, n


def list_parameters() -> int:
    from .. import parameters

    from ..sweep import vehicle

    print("wheel sweeps (a [joint], [body], ... base):")
    for p in parameters.registry().values():
        bounds = f"  ({'; '.join(p.bounds)})" if p.bounds else ""
        print(f"  {p.path:<26s} [{p.unit}]{bounds}")
    print("vehicle sweeps (a [vehicle] base; [i] is a 1-based component: front, rear or FL, FR, RL, RR):")
    for path, (unit, doc) in vehicle.registry().items():
        print(f"  {path:<30s} [{unit}]  {doc}")
    return 0


def chunking(args, sweep: dict) -> tuple[int, int, str]:
    """(chunk_size, batch_size, a note or '') from [sweep] and --chunk-size, --batch-size.

    A batch is the cases one compiled program solves at a time, a chunk the cases written to
    the store at a time: a chunk is a whole number of batches. Given only --chunk-size, the
    batch is the config's, or the largest that divides the chunk (and the note says so).
    """
    chunk = args.chunk_size or sweep.get("chunk_size", schema.SWEEP_DEFAULTS["chunk_size"])
    for flag, n in (("--chunk-size", args.chunk_size), ("--batch-size", args.batch_size)):
        if n is not None and n < 1:
            raise ValueError(f"{flag} {n}: must be at least 1")
    if args.batch_size:
        if chunk % args.batch_size:
            given = f"--chunk-size {chunk}" if args.chunk_size else f"[sweep] chunk_size = {chunk}"
            raise ValueError(
                f"--batch-size {args.batch_size}: must divide {given} (a chunk is a whole number of batches)"
            )
        return chunk, args.batch_size, ""
    batch = min(sweep.get("batch_size", schema.SWEEP_DEFAULTS["batch_size"]), chunk)
    if chunk % batch == 0:
        return chunk, batch, ""
    if not args.chunk_size:  # the config's own mistake
        raise ValueError(f"{args.config}: [sweep] chunk_size = {chunk} must be a multiple of batch_size = {batch}")
    fits = max(d for d in range(1, batch + 1) if chunk % d == 0)
    return (
        chunk,
        fits,
        (
            f"  note            batches of {fits} cases: [sweep] batch_size = {batch} does not divide "
            f"--chunk-size {chunk} (give --batch-size to choose)"
        ),
    )


def run(args):
    if args.list_parameters:
        return list_parameters()
    if args.config is None:
        raise ValueError("sweep: give a sweep TOML (or --list-parameters)")
    if args.clean_shards and args.merge is None:
        raise ValueError("--clean-shards removes merged shard stores; give it with --merge N")
    shard = _parse_shard(args.shard) if args.shard else None
    if args.merge is not None and (shard or args.scheduler):
        raise ValueError("--merge N combines finished shard stores; give it without --shard and --scheduler")
    if args.output_dir:  # known before anything is loaded
        check_outputs(dirs=[args.output_dir])
    stages = Stages(args.quiet)
    overrides = overrides_of(args)
    # the config, the chunking and the store, before JAX starts
    checked = schema.check(args.config, "sweep", overrides)
    chunk_size, batch_size, note = chunking(args, checked.raw["sweep"])
    outputs = checked.raw.get("output", {})
    store = normal(Path(args.output_dir or outputs.get("directory", "out")) / f"{outputs.get('name', 'sweep')}.zarr")
    check_outputs(dirs=[store.parent])
    if store.exists() and not store.is_dir():
        raise ValueError(f"cannot write the store {store}: it is an existing file, not a zarr store")
    if store.exists() and not (args.resume or args.overwrite) and shard is None and args.merge is None:
        raise ValueError(f"{store}: exists; use --resume to continue it or --overwrite to replace it")
    kind = "vehicle" if {"vehicle", "quarter_car"} & set(checked.raw) else "sweep"
    check_xla_flags(kind, args.devices)
    choose_runtime(kind)
    with stages.before_loading("starting JAX"):
        import jax

        # One XLA CPU device per core (or as many as --devices, or the user's XLA_FLAGS, says): must be
        # set before JAX initialises its backend, which parsing the config already does (when main() is
        # called from a process whose JAX is running, keep its devices).
        try:
            if args.devices or xla_device_count() is None:
                jax.config.update("jax_num_cpu_devices", args.devices or os.cpu_count() or 1)
        except RuntimeError:
            note += f"\n  note            JAX is already initialised: using its {len(jax.devices('cpu'))} CPU device(s)"
        setup_jax(args.compilation_cache, not args.no_compilation_cache)
        from ..sweep.spec import load_sweep
    spec = load_sweep(args.config, overrides)  # every other config error is raised here, before any compilation
    spec = dataclasses.replace(spec, chunk_size=chunk_size, batch_size=batch_size)
    stages.done(f"loaded {args.config}")
    from .. import sweep

    print(
        f"jaxwheel sweep {args.config}: {spec.n_cases} cases in {spec.n_chunks} chunks of {spec.chunk_size}, "
        f"swept {', '.join(spec.names)}",
        flush=True,
    )
    for line in description_lines("", overrides):
        print(line, flush=True)
    if note:
        print(note.lstrip("\n"), flush=True)
    if args.merge is not None:
        result = sweep.merge_shards(
            spec,
            args.merge,
            store=store,
            resume=args.resume,
            overwrite=args.overwrite,
            progress=not args.no_progress,
            clean_shards=args.clean_shards,
        )
    else:
        where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{len(jax.devices('cpu'))} CPU device(s)"
        print(f"  running on      {where}" + (f", shard {shard[0]}/{shard[1]}" if shard else ""), flush=True)
        result = sweep.run_sweep(
            spec,
            store=store,
            resume=args.resume,
            overwrite=args.overwrite,
            scheduler=args.scheduler,
            shard=shard,
            progress=not args.no_progress,
        )
    if Path(result.store) == store.resolve():  # the runner keeps it absolute (for Dask workers): print it as given
        result = dataclasses.replace(result, store=store)
    print(result.summary())
    if result.interrupted:
        return 130
    return 0 if result.complete else 1
