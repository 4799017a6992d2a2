"""The ``railvib`` command line: parse, configure JAX, dispatch to the subcommand, and report
every error as one line.

Subcommands:
    railvib optimise  recommend a track construction for a line's speeds (the main job)
    railvib targets   the seed paper's validation targets for a track (a_1(0), 2 P |a_1(0)|, f_pp)
    railvib figures   the seed's Figs. 4-15 as PNG + CSV (and a velocity comparison)
    railvib sweep     a grid of track fields x speeds into a resumable Zarr store

``main`` parses and validates (:mod:`optimise.arguments`), enables float64 and the persistent
compilation cache (:mod:`optimise.cache`; off with ``--no-cache`` or ``RAILVIB_NO_CACHE=1``),
and calls the subcommand's functions.  Errors are one line and exit code 2;
:class:`optimise.problem.ProblemError` (and any refused argument of ``make_problem`` or
``run_sweep``) is reported under the flag of the parameter it names.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

from .arguments import build_parser, check_mode_options
from .cache import enable_compilation_cache
from .printing import field_table, pareto_line, ranking_table

# JAX and the library are imported after the arguments are parsed (``_main``): ``--help`` and
# bad arguments answer at once, and JAX is configured before the library is imported.

__all__ = ["main", "traced_refusal"]

#: make_problem / run_sweep parameter -> the flag that sets it.
FLAGS = {
    "base": "--track",
    "vehicle": "--vehicle",
    "variables": "--vary",
    "axes": "--vary",
    "bounds": "--bounds",
    "speeds": "--speeds",
    "objective": "--objective",
    "aggregation": "--aggregate",
    "weights": "--traffic",
    "load_scale": "--traffic",
    "max_deflection": "--max-deflection",
    "noise": "--noise",
    "out": "--out",
    "shard": "--shard",
}


def _one_line(message) -> str:
    return " ".join(str(message).split())


def traced_refusal(exc: BaseException) -> str | None:
    """The library's own message (one line) when ``exc`` is a check of a traced value that
    refused it inside a compiled program (``equinox.error_if``, raised through a host callback
    whose error text wraps the message in a traceback and advice), else ``None``."""
    text = str(exc)
    marker = "EquinoxRuntimeError: "
    start = text.find(marker)
    if start < 0:
        return None
    message = text[start + len(marker) :].split("\n\n", 1)[0]
    return _one_line(message) or None


def _construction(args, vehicle, speeds, weights, load_scale) -> int:
    from . import interrupt, outputs
    from .inputs import construction_inputs
    from .recommend import OUTPUT_NAMES, PARETO_NAMES, run_recommendation
    from .resources import check_resources

    t0 = time.perf_counter()
    inputs = construction_inputs(args, vehicle, speeds, load_scale)
    if args.starts != 4 or args.steps != 150:
        raise ValueError("--starts and --steps apply to field mode (--vary)")
    estimate = check_resources(args, vehicle, speeds, inputs)
    staged = outputs.stage(
        "--out", args.out, OUTPUT_NAMES + (PARETO_NAMES if args.pareto > 0 else ())
    )  # last check: nothing is written before it
    interrupt.set_message(f"nothing was written to --out {args.out!r} (an earlier output there is unchanged)")
    print(
        f"recommending a construction over {speeds.size} speeds {speeds.min() * 3.6:g}-{speeds.max() * 3.6:g} km/h, "
        f"{len(inputs['combos'])} catalogue combinations, {len(inputs['site'].scenarios)} site scenarios ({estimate})",
        file=sys.stderr,
        flush=True,
    )
    with staged:
        report = run_recommendation(
            inputs["catalogue"],
            inputs["site"],
            inputs["baseline"],
            vehicle,
            speeds,
            staged.path,
            limits=inputs["limits"],
            combos=inputs["combos"],
            excluded=inputs["excluded"],
            objective=args.objective,
            aggregation=args.aggregate,
            weights=weights,
            ground=inputs["ground"],
            tie_db=inputs["tie_db"],
            shares=inputs["shares"],
            line=inputs["line"],
            load_scale=load_scale,
            spacing_bounds=inputs["spacing_bounds"],
            top_k=inputs["top_k"],
            vehicles=inputs["vehicles"],
            pareto=args.pareto > 0,
            progress=lambda m: print(f"  [{time.perf_counter() - t0:6.1f} s] {m}", file=sys.stderr, flush=True),
        )
        outputs.check_report_finite(report)
    if args.json:
        print(json.dumps(report, indent=2, default=lambda v: None))
    else:
        print(ranking_table(report))
        print(f"wrote {', '.join(report['files'])} to {args.out}/")
    return 0


def _optimise(args) -> int:
    from .inputs import build_vehicle, parse_bounds, parse_speeds, read_fleet, read_traffic
    from .problem import design_load, make_problem
    from .run import OUTPUT_NAMES, PARETO_NAMES, run_optimisation
    from .tracks_io import load_track

    check_mode_options(args)
    base = load_track(args.track)
    vehicle = build_vehicle(args)
    if (
        args.fleet is not None
    ):  # the fleet's heaviest vehicle stands for it where one vehicle is needed (loads, the report)
        vehicle = max(read_fleet(args, args.fleet)[0], key=design_load)
    speeds = parse_speeds(args.speeds)
    weights = load_scale = None
    if args.aggregate == "traffic":
        if args.traffic is None:
            raise ValueError("--aggregate traffic needs --traffic FILE.csv")
        if args.speeds != args.speeds_default:
            raise ValueError(
                f"--speeds {args.speeds} and --aggregate traffic: the speeds are --traffic's speed_km_per_h column; leave --speeds out"
            )
        speeds, weights, loads = read_traffic(args.traffic)
        load_scale = None if loads is None else loads / design_load(vehicle)
    elif args.traffic is not None:
        raise ValueError("--traffic is only used with --aggregate traffic")
    if not 1 <= args.starts <= 64:
        raise ValueError(f"--starts {args.starts} must be in [1, 64]")
    if not 1 <= args.steps <= 5000:
        raise ValueError(f"--steps {args.steps} must be in [1, 5000]")
    if not 0 <= args.pareto <= 33 or args.pareto == 1:
        raise ValueError(f"--pareto {args.pareto}: 0 (off) or 2 to 33 points")
    if not (math.isfinite(args.max_deflection) and 0.01 <= args.max_deflection <= 100.0):
        raise ValueError(f"--max-deflection {args.max_deflection:g} mm must be in [0.01, 100] mm")
    if args.vary is None:
        return _construction(args, vehicle, speeds, weights, load_scale)
    from . import interrupt, outputs
    from .choices import GROUND_OBJECTIVES
    from .resources import check_resources

    if args.objective in GROUND_OBJECTIVES:
        raise ValueError(f"--objective {args.objective} applies to construction mode (without --vary)")
    variables = tuple(v.strip() for v in args.vary.split(",") if v.strip())
    bounds = parse_bounds(args.bounds)
    for name in bounds:
        if name not in variables:
            raise ValueError(
                f"--bounds {name}: {name!r} is not a design variable (--vary {args.vary}): bounds apply to varied fields only"
            )
    problem = make_problem(
        base,
        vehicle,
        speeds,
        variables=variables,
        bounds=bounds,
        objective=args.objective,
        aggregation=args.aggregate,
        weights=weights,
        load_scale=load_scale,
        max_deflection=args.max_deflection * 1e-3,
        noise=args.noise,
    )
    estimate = check_resources(args, vehicle, speeds)
    staged = outputs.stage(
        "--out", args.out, OUTPUT_NAMES + (PARETO_NAMES if args.pareto > 0 else ())
    )  # last check: nothing is written before it
    interrupt.set_message(f"nothing was written to --out {args.out!r} (an earlier output there is unchanged)")
    print(
        f"optimising {', '.join(variables)} over {speeds.size} speeds "
        f"{speeds.min() * 3.6:g}-{speeds.max() * 3.6:g} km/h ({args.starts} starts, <= {args.steps} steps; {estimate})",
        file=sys.stderr,
        flush=True,
    )

    def progress(step, value):
        if step == 1 or step % 10 == 0:
            print(f"  step {step:4d}: best objective {value:8.3f} dB", file=sys.stderr, flush=True)

    with staged:
        report = run_optimisation(
            problem,
            staged.path,
            n_starts=args.starts,
            max_steps=args.steps,
            progress=progress,
            pareto_points=args.pareto,
        )
        outputs.check_report_finite(report)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(field_table(report))
        if "pareto_front" in report:
            print(pareto_line(report, args.noise))
        print(
            f"wrote report.json, levels.csv, levels.png, convergence.png{', pareto.csv, pareto.png' if 'pareto_front' in report else ''} to {args.out}/"
        )
    return 0


def _sweep(args) -> int:
    import jax

    from .inputs import build_vehicle, parse_axis, parse_speeds
    from .sweep import (
        EVALUATIONS_PER_BATCH,
        check_sweep_inputs,
        heat_map_record,
        plot_sweep,
        record_heat_map,
        run_sweep,
    )
    from .tracks_io import load_track

    axes = [parse_axis(v) for v in args.vary]
    base = load_track(args.track)
    vehicle = build_vehicle(args)
    speeds = parse_speeds(args.speeds)
    shard = (0, 1)
    if args.shard is not None:
        try:
            i, n = (int(v) for v in args.shard.split("/"))
        except ValueError:
            raise ValueError(f"--shard {args.shard!r}: expected INDEX/COUNT, e.g. 0/2") from None
        if not (n >= 1 and 0 <= i < n):
            raise ValueError(f"--shard {args.shard!r}: need 0 <= INDEX < COUNT")
        shard = (i, n)
    elif jax.process_count() > 1:  # after jax.distributed.initialize()
        shard = (jax.process_index(), jax.process_count())
    from . import interrupt, outputs
    from .choices import GROUND_OBJECTIVES
    from .resources import check_sweep, max_time

    if args.objective in GROUND_OBJECTIVES:
        raise ValueError(f"--objective {args.objective} applies to railvib optimise in construction mode, not to sweep")
    out = outputs.check_store_path("--out", args.out)
    png = out.with_suffix(".png")
    if shard == (0, 1):
        outputs.check_own_file("--out", args.out, png, heat_map_record(out))
    check_sweep_inputs(base, vehicle, axes, speeds, out, objective=args.objective, shard=shard)
    n_points = math.prod(len(a.values) for a in axes) * speeds.size
    estimate = check_sweep(n_points // shard[1], vehicle, max_time(args), EVALUATIONS_PER_BATCH)
    print(
        f"sweep: {' x '.join(f'{a.name}[{len(a.values)}]' for a in axes)} x {speeds.size} speeds = {n_points} points on "
        f"{jax.local_device_count()} device(s); {estimate}",
        file=sys.stderr,
        flush=True,
    )
    interrupt.set_message(
        f"the sweep store {args.out!r} keeps every finished unit: run the same command again to resume"
    )
    summary = run_sweep(
        base,
        vehicle,
        axes,
        speeds,
        out,
        objective=args.objective,
        shard=shard,
        progress=lambda m: print(m, file=sys.stderr, flush=True),
    )
    if shard == (0, 1):
        outputs.check_own_file(
            "--out", args.out, png, heat_map_record(out)
        )  # nothing of the user's took its place meanwhile
        if plot_sweep(out, png):
            record_heat_map(out, png)
            print(f"heat map: {png}")
    print(f"sweep store: {out} ({summary['computed']} units computed this run; xarray.open_zarr('{out}'))")
    return 0


def _figures(args) -> int:
    """``railvib figures``: the seed's figures, or with ``--trains`` / ``--rail`` those of trains
    or of the rail models, into ``args.out`` (checked before any work)."""
    from . import interrupt, outputs

    if args.trains and args.rail:
        raise ValueError("--trains and --rail: choose one (each writes its own figures)")
    if args.trains:
        from .figures_trains import OUTPUT_NAMES
    elif args.rail:
        from .figures_rail import OUTPUT_NAMES
    else:
        from .figures_seed import OUTPUT_NAMES
    staged = outputs.stage("--out", args.out, OUTPUT_NAMES)  # checked before any work
    interrupt.set_message(f"nothing was written to --out {args.out!r} (earlier figures there are unchanged)")
    progress = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    with staged:
        if args.trains:
            from .figures_trains import make_train_figures

            summary = make_train_figures(staged.path, progress=progress)
            (staged.path / "trains_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        elif args.rail:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            from .figures_rail import make_rail_figures

            summary = make_rail_figures(staged.path, plt, progress=progress)
            (staged.path / "rail_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        else:
            from .figures_seed import make_figures

            make_figures(staged.path, include_velocity=not args.no_velocity, progress=progress)
    if args.trains:
        print(f"wrote trains.png, axle_spacing.png (and CSV) and trains_summary.json to {args.out}/")
    elif args.rail:
        print(f"wrote rail_models.png, sidebands.png, fig15_exact.png (and CSV) and rail_summary.json to {args.out}/")
    else:
        print(f"wrote figures 4-15 (PNG, CSV) and summary.json to {args.out}/")
    return 0


def _targets(args) -> int:
    """``railvib targets``: the validation targets of ``--track`` under ``--load``."""
    from .targets import print_targets, targets
    from .tracks_io import load_track

    result = targets(load_track(args.track), args.load)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_targets(result)
    return 0


def _unexpected(exc) -> int:
    """One line for an error nobody anticipated (the traceback with RAILVIB_DEBUG=1)."""
    if os.environ.get("RAILVIB_DEBUG", "") not in ("", "0"):
        raise exc
    text = str(exc).strip().splitlines()
    detail = text[0] if text else ""
    if "RESOURCE_EXHAUSTED" in str(exc) or isinstance(exc, MemoryError):
        print(
            "railvib: error: out of memory: make the run smaller (fewer speeds, grid points or --starts)",
            file=sys.stderr,
        )
        return 2
    print(
        f"railvib: error: unexpected {type(exc).__name__}: {detail[:300]} (RAILVIB_DEBUG=1 shows the traceback; please report it)",
        file=sys.stderr,
    )
    return 1


def main(argv=None) -> int:
    """The command line.  Called as the program (``argv`` None), Ctrl-C and SIGTERM are answered
    with one line and exit code 130/143 at once (:mod:`optimise.interrupt`); in-process callers
    get ``KeyboardInterrupt`` as usual (then one line and 130 too)."""
    if argv is None:
        from . import interrupt

        interrupt.install()
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("railvib: interrupted (Ctrl-C): nothing more was written", file=sys.stderr)
        return 130


def _main(argv) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    cache = not (getattr(args, "no_cache", False) or os.environ.get("RAILVIB_NO_CACHE", "") not in ("", "0"))
    if cache:
        # XLA never writes a program holding a host callback to the persistent cache, and
        # equinox.error_if (the library's checks of traced values) raises through one.  Every
        # value this command passes to the library is validated before any work (make_problem,
        # run_sweep), so inside its compiled programs those checks return NaN instead
        # (equinox's EQX_ON_ERROR=nan, read when equinox is first imported), and the programs
        # are cached.  An EQX_ON_ERROR of the user's own wins.
        os.environ.setdefault("EQX_ON_ERROR", "nan")
    import railvib_jax  # creates no array: XLA's flags are read at the first computation

    # Before the first computation: shorter XLA compiles with the same results, and LLVM's O1
    # (shorter still, slower vectorised run time) except for a sweep, which is run-time bound.
    railvib_jax.fast_cpu_compilation(low_optimization=args.command != "sweep")
    import jax

    jax.config.update("jax_enable_x64", True)
    if cache:
        enable_compilation_cache()
    from railvib_jax import InputError

    try:
        if args.command == "optimise":
            return _optimise(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "figures":
            return _figures(args)
        if args.command == "targets":
            return _targets(args)
    except InputError as exc:
        if exc.function in ("make_problem", "run_sweep"):
            flag = FLAGS.get(exc.parameter, exc.parameter)
            print(f"railvib: error: {flag}: {_one_line(exc.detail)}", file=sys.stderr)
        else:
            print(f"railvib: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as exc:
        print(f"railvib: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"railvib: error: {exc.strerror or exc}{f' ({exc.filename})' if exc.filename else ''}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        raise
    except RuntimeError as exc:
        refusal = traced_refusal(exc)
        if refusal is None:
            return _unexpected(exc)
        print(f"railvib: error: {refusal}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - the command line never shows a traceback
        return _unexpected(exc)
    parser.error(f"unknown command {args.command!r}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
