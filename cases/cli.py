"""The ``landslide-vv`` command: list, run, validate, report."""

from __future__ import annotations

import argparse
import os
import sqlite3
import sys
import time
from collections import Counter
from collections.abc import Callable
from contextlib import closing
from pathlib import Path

from cases.case import Case, CaseError, parse_sets
from cases.convergence import converge, format_study
from cases.criteria import run_outcomes
from cases.declarative import REFERENCE_DIRS_ENV, load_case_file
from cases.errors import (
    STORE_ERRORS,
    EnvironmentFaultError,
    check_store,
    describe_os_error,
    describe_store_error,
    ensure_writable_dir,
)
from cases.faults import (
    clear_interrupted,
    interrupted_validate,
    record_dir,
    run_local,
    stop_on_sigterm,
)
from cases.gate import DEFAULT_SELF_REFERENCE, DEFAULT_THRESHOLDS, main_check
from cases.harness import (
    CHECKPOINT_FILE,
    DEFAULT_CHECKPOINT_EVERY_S,
    DEFAULT_RUNS,
    run_case,
    variant_tag,
)
from cases.limits import (
    add_limit_arguments,
    check_run,
    current_limits,
    lattice_guard,
    lattice_limit,
    limits_environment,
)
from cases.registry import CATALOGUE, get_case
from cases.show import draw_setup
from cases.stability import (
    add_stability_parser,
    cmd_stability,
    sweep_grids,
)
from cases.trade import add_trade_parser, cmd_trade
from reports.store import default_history_path, latest_runs, open_store, record_result
from solver.config import ConfigError

# Rough throughput for the cost estimate of `list` (fluid particle-steps per second on the
# 2-core reference machine, measured on the stratified column); `make bench` measures it.
# Granular runs are 4-15x slower per particle-step and explicit viscosity adds steps, so
# `list` also prints the latest measured wall time of each tier where one exists.
ESTIMATE_PARTICLE_STEPS_PER_S = 4.0e5


def _load(name: str | None, case_file: str | None) -> Case:
    """The case a --case-file declares, else the catalogue case called ``name``."""
    if case_file:
        return load_case_file(case_file)
    if name is None:
        raise CaseError("name a catalogue case or give --case-file PATH")
    return get_case(name)


def _measured_runs(history: Path) -> dict[tuple[str, str, float, float], dict]:
    """The latest finished run of each (case, tier, dx, t_end) in the store and in
    reports/recorded, so a tier is matched only by runs of its own size and length."""
    # imported here: the report modules load matplotlib, which the other commands do not need
    from reports.build import load_runs
    from reports.recorded import RECORDED

    runs = load_runs(RECORDED)
    if history.exists():  # listing must not create a store
        with closing(open_store(history)) as conn:
            runs += latest_runs(conn)
    latest: dict[tuple[str, str, float, float], dict] = {}
    for r in runs:
        if r.get("status") not in ("ok", "warning") or not r.get("wall_s"):
            continue
        key = (r["case"], r["tier"], r["dx"], r["t_end"])
        if key not in latest or r["started_utc"] > latest[key]["started_utc"]:
            latest[key] = r
    return latest


def cmd_list(args: argparse.Namespace) -> int:
    files = [load_case_file(path) for path in args.case_file]
    measured = _measured_runs(Path(args.history) if args.history else default_history_path())
    for case in files or CATALOGUE.values():
        print(f"{case.name}  [{case.kind}]  {case.title}")
        for tier_name, tier in case.tiers.items():
            params = case.resolve(tier_name)
            scene = case.build(params)
            n = scene.particles.n_fluid
            dt = scene.numerics.cfl * scene.numerics.h_m / scene.numerics.c0_m_s
            cost = n * params["t_end"] / dt
            print(
                f"  {tier_name:9s} dx = {tier.dx_m:<7g} m  t_end = {tier.t_end_s:<6g} s  "
                f"{n:>7d} particles  ~{cost:.2e} particle-steps  "
                f"~{cost / ESTIMATE_PARTICLE_STEPS_PER_S:.0f} s   {tier.description}"
            )
            run = measured.get((case.name, tier_name, params["dx"], params["t_end"]))
            if run is not None:
                threads = run.get("machine", {}).get("threads")
                on = f"{threads} thread(s)" if threads else "threads not recorded"
                print(
                    f"  {'':9s} measured {run['wall_s']:.0f} s wall, {run['n_steps']} steps: "
                    f"{run['variant']}, {on}, {run['started_utc'][:10]}"
                )
        if case.variants:
            print(f"  variants: {', '.join(case.variants)}")
    return 0


def _print_result(result: dict, out: Path) -> None:
    wall = result.get("_reused") or f"{result['wall_s']:.1f} s wall"
    print(
        f"{result['case']} [{result['tier']}] {result['variant']}: status {result['status']}, "
        f"{result['n_particles']} particles, {result['n_steps']} steps, "
        f"{wall} -> {out / 'result.json'}"
    )
    if result.get("failure"):
        print(f"  {result['failure']}")
    for ev in result["events"][:3]:
        print(f"  event: {ev['message']}")
    for key, value in result["metrics"].items():
        print(f"  {key:36s} {value:.6g}" if isinstance(value, float) else f"  {key} {value}")


def cmd_run(args: argparse.Namespace) -> int:
    case = _load(args.case, args.case_file)
    params = case.resolve(args.tier, dx=args.dx, variant=args.variant, sets=parse_sets(args.set))
    out = (
        Path(args.out)
        if args.out
        else DEFAULT_RUNS / case.name / args.tier / variant_tag(case, params, args.tier)
    )
    check_run(case, params)  # size and step bounds before a folder is made (cases/limits.py)
    # the environment's faults before any computing (cases/errors.py)
    ensure_writable_dir(out, "--out DIR")
    history = args.history or default_history_path()
    check_store(history)
    try:
        result = run_case(
            case,
            params,
            out,
            tier=args.tier,
            force=args.force,
            progress=not args.quiet,
            vtk_every=args.vtk,
            resume=args.resume,
            checkpoint_every_s=args.checkpoint_every,
        )
    except OSError as err:  # the run's own files (a disk that filled up while it ran)
        err.filename = err.filename or str(out)
        raise EnvironmentFaultError(describe_os_error(err, "run folder", "--out DIR")) from None
    except KeyboardInterrupt:
        ckpt = out / CHECKPOINT_FILE
        hint = f"; --resume continues from {ckpt}" if ckpt.exists() else ""
        print(f"landslide-vv run: interrupted{hint}", file=sys.stderr)
        return 130
    _print_result(result, out)
    if result.get("failure"):
        # the stability message goes to stderr too, where errors are looked for
        print(f"landslide-vv run: stopped: {result['failure']}", file=sys.stderr)
    try:
        record_result(result, args.history)
    except STORE_ERRORS as err:
        raise EnvironmentFaultError(
            f"{describe_store_error(err, history)}. The result is kept in {out / 'result.json'}"
            f"; once the store is fixed, record it with: landslide-vv record {out}"
        ) from None
    return 3 if result["status"] == "unstable" else 0


def numba_thread_limit() -> int:
    """The most numba threads a process gets here ($NUMBA_NUM_THREADS, else the cores)."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def _validate_task(
    name: str,
    case_file: str | None,
    tier: str,
    sets: dict[str, str],
    dx: float | None,
    out: str,
    force: bool,
    progress: bool,
    threads: int,
    resume: bool = False,
    checkpoint_every_s: float = DEFAULT_CHECKPOINT_EVERY_S,
) -> dict:
    """One run of the validation matrix (a module-level function, so workers can pickle it).

    ``threads`` caps the numba threads at the worker's ``NUMBA_NUM_THREADS``; 0 takes them all."""
    import numba

    most = numba.config.NUMBA_NUM_THREADS
    numba.set_num_threads(min(threads, most) if threads > 0 else most)
    case = _load(name, case_file)
    params = case.resolve(tier, dx=dx, sets=sets)
    try:
        return run_case(
            case,
            params,
            Path(out),
            tier=tier,
            force=force,
            progress=progress,
            resume=resume,
            checkpoint_every_s=checkpoint_every_s,
        )
    except OSError as err:  # the run's own files: named, and plain text across processes
        err.filename = err.filename or out
        raise EnvironmentFaultError(describe_os_error(err, "run folder", "--runs DIR")) from None


def _run_on_dask(address: str, calls: list[tuple], report: Callable[[dict], None]) -> None:
    """Submit the validation tasks to the Dask cluster at ``address``; results come back to
    this process, which alone records them (the workers only write their run folders)."""
    try:
        import distributed
    except ImportError as err:
        raise CaseError(
            "--scheduler needs dask.distributed, which is not installed (pip install distributed)"
        ) from err
    try:
        # waits up to dask's distributed.comm.timeouts.connect (30 s unless configured)
        client = distributed.Client(address)
    except (OSError, TimeoutError, ValueError) as err:
        raise CaseError(f"--scheduler {address!r}: no Dask scheduler answers ({err})") from err
    with client:
        # pure=False: a run is not a pure function of its arguments (it reads and writes its
        # folder), so identical calls are not deduplicated
        futures = [client.submit(_validate_task, *c, pure=False) for c in calls]
        for fut in distributed.as_completed(futures):
            report(fut.result())


def cmd_validate(args: argparse.Namespace) -> int:
    # case files are validated by themselves unless --cases adds catalogue cases
    files = {load_case_file(path).name: path for path in args.case_file}
    names = [*(args.cases or ([] if files else CATALOGUE)), *files]
    runs = Path(args.runs)
    # the environment's faults before any computing (cases/errors.py)
    ensure_writable_dir(runs, "--runs DIR")
    check_store(args.history or default_history_path())
    tasks = []
    for name in names:
        case = _load(name, files.get(name))
        if args.tier not in case.tiers:
            print(f"{name}: no tier {args.tier!r}, skipped")
            continue
        for entry in case.matrix(args.tier):
            sets = {k: str(v) for k, v in entry.items()}
            params = case.resolve(args.tier, sets=sets)
            out = runs / case.name / args.tier / variant_tag(case, params, args.tier)
            tasks.append((name, sets, None, out))
        # the resolutions of the case's convergence study, where `converge` will look for them
        for dx in case.spec.convergence.dx.get(args.tier, ()):
            tasks.append(
                (name, {}, dx, runs / name / f"converge-{args.tier}" / "default" / f"dx={dx:g}")
            )
    jobs = max(1, min(args.jobs, len(tasks)))
    # on a cluster a task uses all of its worker's numba threads (0), set by NUMBA_NUM_THREADS
    threads = 0 if args.scheduler else max(1, (os.cpu_count() or 1) // jobs)
    # a worker takes at most NUMBA_NUM_THREADS threads (_validate_task): say what it gets
    threads = min(threads, numba_thread_limit()) if threads else 0
    n_unstable = 0
    done: list[dict] = []
    bar = _progress_bar(len(tasks), args.quiet)

    def report(result: dict) -> None:
        nonlocal n_unstable
        _record_kept(result, args.history, runs)
        n_unstable += result["status"] == "unstable"
        if result.get("failure"):
            print(f"{result['case']}: stopped: {result['failure']}", file=sys.stderr, flush=True)
        done.append(result)
        (outcome,) = run_outcomes([result])
        took = result.get("_reused") or f"{result['wall_s']:.1f} s"
        bar.update(1)
        bar.write(
            f"[{len(done)}/{len(tasks)}] {result['case']} [{args.tier}] dx={result['dx']:g} "
            f"{result['variant']}: {result['status']}, {outcome.outcome} ({took})",
            file=sys.stdout,
        )

    calls = [
        (
            n,
            files.get(n),
            args.tier,
            s,
            dx,
            str(o),
            args.force,
            not args.quiet and jobs == 1 and not args.scheduler,
            threads,
            args.resume,
            args.checkpoint_every,
        )
        for n, s, dx, o in tasks
    ]
    finished: set[int] = set()

    def finish(k: int, result: dict) -> None:
        report(result)
        finished.add(k)
        clear_interrupted(tasks[k][3])

    started = time.time()
    try:
        if args.scheduler:
            _run_on_dask(args.scheduler, calls, report)
        else:
            # one by one, or in spawned worker processes, stopped at once on an interrupt
            run_local(calls, jobs, _validate_task, finish)
    except KeyboardInterrupt:
        bar.close()
        outs = [t[3] for t in tasks]
        return interrupted_validate(args.argv, outs, finished, started, args.history)
    bar.close()
    for name in names:
        case = _load(name, files.get(name))
        dxs = case.spec.convergence.dx.get(args.tier)
        if dxs:
            study = converge(case, dxs, tier=args.tier, runs_dir=runs, progress=False)
            print(format_study(study), flush=True)
    if not args.no_stability:
        # the default stability maps (issue: each case's grid at the smoke tier, in minutes)
        for name in names:
            grids = get_case(name).spec.stability.grids
            if grids:
                points = sweep_grids(
                    get_case(name),
                    grids,
                    tier="smoke",
                    runs_dir=runs,
                    force=args.force,
                )
                counts = Counter(p.classification for p in points)
                print(
                    f"{name}: stability map of {len(points)} point(s): "
                    + ", ".join(f"{n} {c}" for c, n in sorted(counts.items())),
                    flush=True,
                )
    if not args.no_report:
        from reports.build import build_site
        from reports.recorded import RECORDED

        index = build_site(
            runs, Path(args.site), Path(args.history) if args.history else None, RECORDED
        )
        print(f"report: {index}")
    where = (
        f"on the Dask cluster at {args.scheduler}"
        if args.scheduler
        else f"with {jobs} worker(s) x {threads} thread(s)"
    )
    print(
        f"validate: done, {len(tasks)} run(s) {where}; "
        f"{n_unstable} stopped by their stability checks, as recorded in their results"
    )
    summary, n_unexpected = validate_summary(done)
    print(summary)
    return 1 if n_unexpected else 0


def _progress_bar(total: int, quiet: bool):
    """N/M counter with the overall ETA on stderr (tqdm); its write() prints the run lines."""
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc="validate", file=sys.stderr, disable=quiet)


def validate_summary(results: list[dict]) -> tuple[str, int]:
    """The closing summary of validate (runs, reused, passed, failed by kind, the unexpected
    ones by name) and the number of unexpected failures, which sets the exit status."""
    outcomes = [run_outcomes([r])[0] for r in results]  # each run judged alone
    n = Counter(o.outcome for o in outcomes)
    n_failed = n["expected-fail"] + n["reported"] + n["unexpected-fail"]
    lines = [
        f"validate summary: {len(results)} run(s), "
        f"{sum(bool(r.get('_reused')) for r in results)} reused; {n['passed']} passed, "
        f"{n_failed} failed: {n['expected-fail']} expected-fail, {n['reported']} missed a "
        f"reported criterion (paper values; not gated), {n['unexpected-fail']} unexpected-fail"
    ]
    for o in outcomes:
        if o.outcome in ("unexpected-fail", "reported"):
            what = "; ".join(
                f"{v.criterion.name} ({v.value if v.margin is None else f'{v.value:.4g}'})"
                for v in o.failed
                if v.verdict == "fail"
            )
            lines.append(f"  {o.outcome}: {o.key}: {what}")
    return "\n".join(lines), n["unexpected-fail"]


def _record_kept(result: dict, history: str | None, runs: Path) -> None:
    """Record a run whose result.json is written; a store fault says how to record it later."""
    try:
        record_result(result, history)
    except STORE_ERRORS as err:
        raise EnvironmentFaultError(
            f"{describe_store_error(err, history or default_history_path())}. The results so "
            f"far are kept in their run folders under {runs}; once the store is fixed, record "
            f"them with: landslide-vv record {runs}"
        ) from None


def cmd_report(args: argparse.Namespace) -> int:
    from reports.build import build_site
    from reports.recorded import RECORDED

    history = Path(args.history) if args.history else None
    print(build_site(Path(args.runs), Path(args.site), history, RECORDED))
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    case = get_case(args.case)
    params = case.resolve(args.tier, dx=args.dx, variant=args.variant, sets=parse_sets(args.set))
    out = Path(args.out) if args.out else DEFAULT_RUNS.parent / "setup" / f"{case.name}.png"
    check_run(case, params)
    print(draw_setup(case, params, out))
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    return record_dir(args.dirs, args.history)


def cmd_converge(args: argparse.Namespace) -> int:
    case = get_case(args.case)
    for dx in args.dx:  # every resolution's size before the first one runs
        params = case.resolve(args.tier, dx=dx, variant=args.variant, sets=parse_sets(args.set))
        check_run(case, params)
    study = converge(
        case,
        args.dx,
        tier=args.tier,
        runs_dir=Path(args.runs),
        sets=parse_sets(args.set),
        variant=args.variant,
        force=args.force,
        progress=not args.quiet,
    )
    print(format_study(study))
    return 0


def cmd_history(args: argparse.Namespace) -> int:
    # imported here: the report modules load matplotlib, which the other commands do not need
    from reports.figures.history import format_history, history_rows

    path = Path(args.history) if args.history else default_history_path()
    if not path.exists():
        raise CaseError(f"no result store at {path} (run or validate first, or give --history)")
    with closing(open_store(path)) as conn:
        rows = history_rows(conn, args.metric, case=args.case, tier=args.tier)
    print(format_history(rows))
    return 0 if rows else 1


def cmd_check(args: argparse.Namespace) -> int:
    return main_check(
        history=args.history,
        tier=args.tier,
        do_bless=args.bless,
        thresholds_path=args.thresholds,
        self_reference_path=args.self_reference,
        runs_dir=args.runs,
        spread_from=args.spread_from,
        show_all=args.all,
        bless_cases=args.cases,
        cases=args.cases,
        require_all=args.require_all,
    )


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value >= 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expects seconds >= 0 (0: never), got {text!r}")
    return value


def _add_checkpoint_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue an unfinished run from its checkpoint.npz (same inputs only)",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=_seconds,
        default=DEFAULT_CHECKPOINT_EVERY_S,
        metavar="S",
        help=f"write checkpoint.npz every S wall seconds (default {DEFAULT_CHECKPOINT_EVERY_S:g}"
        ", 0: never)",
    )


# Help lines of the options declared without one (filled in by _fill_help), by destination;
# (command, destination) entries override. Every command's output folder is --out; the older
# names (--runs, --site) stay as aliases.
HELP = {
    "case": "catalogue case name (landslide-vv list shows them)",
    "tier": "resolution and duration: smoke, standard, paper or long",
    "dx": "particle spacing in metres (overrides the tier's)",
    "variant": "a named variant of the case (landslide-vv list shows them)",
    "set": "override one parameter, e.g. --set c0=40 (repeatable)",
    "out": "output folder of the run (default reports/runs/<case>/<tier>/<variant>)",
    "quiet": "no progress output",
    "force": "recompute even if a result of the same inputs exists",
    "runs": "runs folder: results are written (and looked for) below it (--runs: old name)",
    "site": "folder the HTML report is written to (--site: old name)",
    "cases": "only these cases",
    "no_report": "do not rebuild the HTML report at the end",
    "thresholds": "experiment thresholds file (default: every case folder's criteria.json)",
    "self_reference": (
        "self-reference file (default: every case folder's self_reference.json; --bless "
        "writes each case into its own folder)"
    ),
    "grid": "one axis of the grid: KEY=V1,V2,... (repeatable)",
    "name": "name of the study (its folder under trade-<tier>/)",
    ("show", "out"): "PNG file to write (default reports/setup/<case>.png)",
    ("validate", "runs"): "runs folder to write every run under (--runs: old name)",
    ("converge", "dx"): "the resolutions, coarsest to finest or any order (at least two)",
    ("converge", "runs"): "runs folder to write the study under (--runs: old name)",
    ("report", "runs"): "runs folder to draw from",
    ("report", "site"): "folder to write index.html to (--site: old name)",
}
EXAMPLES = {
    "list": "landslide-vv list",
    "run": "landslide-vv run poiseuille --tier smoke --set c0=40",
    "show": "landslide-vv show slope-basin --out setup.png",
    "validate": "landslide-vv validate --tier smoke --cases poiseuille couette",
    "converge": "landslide-vv converge poiseuille --dx 0.01 0.005 0.0025",
    "report": "landslide-vv report --out reports/site",
    "check": "landslide-vv check --tier smoke --cases poiseuille",
    "history": "landslide-vv history u_l2_rel_max --case poiseuille",
    "stability": "landslide-vv stability stratified-column --grid cfl=0.5,1.25,2.5",
    "trade": "landslide-vv trade grilli-submerged --recorded-only",
    "record": "landslide-vv record reports/runs/poiseuille",
}


def _fill_help(ap: argparse.ArgumentParser) -> None:
    """Give every option of every command a help line and every command an example."""
    for action in ap._actions:
        if not isinstance(action, argparse._SubParsersAction):
            continue
        for command, parser in action.choices.items():
            if command in EXAMPLES:
                parser.epilog = f"example: {EXAMPLES[command]}"
            for opt in parser._actions:
                if opt.help is None:
                    opt.help = HELP.get((command, opt.dest), HELP.get(opt.dest))


class _Version(argparse.Action):
    """--version: the package version and the commit (of the checkout, or built from)."""

    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib.metadata import PackageNotFoundError, version

        from cases.harness import git_commit

        try:
            number = version("landslide-vv")
        except PackageNotFoundError:
            number = "unknown"
        print(f"landslide-vv {number} (commit {git_commit()})")
        parser.exit()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="landslide-vv", description=__doc__)
    ap.add_argument("--version", action=_Version, help="print the version and commit, and exit")
    sub = ap.add_subparsers(dest="command", required=True)
    case_file_help = "a TOML case file (schema: cases/schema.py); repeatable"
    ls = sub.add_parser("list", help="cases, tiers, particle counts and cost estimates")
    ls.add_argument("--case-file", action="append", default=[], metavar="PATH", help=case_file_help)
    ls.add_argument("--history", help="result store to read measured wall times from")
    r = sub.add_parser("run", help="run one case")
    r.add_argument("case", nargs="?")
    r.add_argument("--case-file", metavar="PATH", help="a TOML case file instead of a case name")
    r.add_argument("--tier", default="smoke")
    r.add_argument("--dx", type=float)
    r.add_argument("--variant")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    r.add_argument("--out")
    r.add_argument("--force", action="store_true", help="recompute even if inputs match")
    r.add_argument("--quiet", action="store_true")
    r.add_argument("--history", help="result store (default reports/history.sqlite)")
    r.add_argument("--vtk", type=float, metavar="DT", help="also write VTK snapshots every DT s")
    _add_checkpoint_arguments(r)
    sh = sub.add_parser("show", help="draw the initial set-up of a case (PNG)")
    sh.add_argument("case")
    sh.add_argument("--tier", default="smoke")
    sh.add_argument("--dx", type=float)
    sh.add_argument("--variant")
    sh.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    sh.add_argument("--out")
    v = sub.add_parser("validate", help="run the validation matrix of every case and report")
    v.add_argument("--tier", default="standard")
    v.add_argument("--cases", nargs="*")
    v.add_argument("--case-file", action="append", default=[], metavar="PATH", help=case_file_help)
    v.add_argument("--out", "--runs", dest="runs", default=str(DEFAULT_RUNS))
    v.add_argument("--site", default=str(DEFAULT_RUNS.parent / "site"))
    v.add_argument("--force", action="store_true")
    v.add_argument("--no-report", action="store_true")
    v.add_argument(
        "--no-stability", action="store_true", help="skip the default stability maps (smoke tier)"
    )
    v.add_argument("--quiet", action="store_true")
    v.add_argument("--history", help="result store (default reports/history.sqlite)")
    v.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes (numba threads per worker = cores / jobs)",
    )
    v.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the tasks on this dask.distributed scheduler (e.g. tcp://host:8786) instead "
        "of local processes; the workers must see the same --runs folder",
    )
    _add_checkpoint_arguments(v)
    cv = sub.add_parser("converge", help="run a case at several dx and fit the observed order")
    cv.add_argument("case")
    cv.add_argument("--dx", type=float, nargs="+", required=True)
    cv.add_argument("--tier", default="standard")
    cv.add_argument("--variant")
    cv.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    cv.add_argument("--out", "--runs", dest="runs", default=str(DEFAULT_RUNS))
    cv.add_argument("--force", action="store_true")
    cv.add_argument("--quiet", action="store_true")
    rep = sub.add_parser("report", help="write the HTML report from the recorded runs")
    rep.add_argument("--runs", default=str(DEFAULT_RUNS))
    rep.add_argument("--out", "--site", dest="site", default=str(DEFAULT_RUNS.parent / "site"))
    rep.add_argument("--history", help="result store (default reports/history.sqlite)")
    c = sub.add_parser(
        "check",
        help="regression gate: latest results against self-references "
        "and experiment thresholds (exit 1 on a regression)",
    )
    c.add_argument(
        "--history",
        help="result store (default: $LANDSLIDE_VV_HISTORY, else reports/history.sqlite)",
    )
    c.add_argument("--tier", default="smoke")
    c.add_argument(
        "--bless",
        action="store_true",
        help="write the latest --tier results as the new self-reference",
    )
    c.add_argument(
        "--spread-from",
        nargs=2,
        metavar=("RUNS_A", "RUNS_B"),
        help="with --bless: two run folders of the same inputs; rel_tol from their measured spread",
    )
    c.add_argument(
        "--cases",
        nargs="+",
        metavar="CASE",
        help="check (or with --bless: bless) only these cases; other entries are kept as they are",
    )
    c.add_argument(
        "--require-all",
        action="store_true",
        help="fail when a self-referenced run is missing (default: missing runs are listed, "
        "not failed, since a case not run has not regressed)",
    )
    c.add_argument("--thresholds", default=str(DEFAULT_THRESHOLDS))
    c.add_argument("--self-reference", default=str(DEFAULT_SELF_REFERENCE))
    c.add_argument("--runs", help="first record every result.json below this folder")
    c.add_argument("--all", action="store_true", help="list passing checks too")
    hi = sub.add_parser(
        "history",
        help="one metric across commits, one row per commit, with change points "
        "(e.g. landslide-vv history u_l2_rel_max --case poiseuille)",
    )
    hi.add_argument("metric", help="a metric name of result.json, e.g. u_l2_rel_max")
    hi.add_argument("--case", help="only this case")
    hi.add_argument("--tier", help="only this tier")
    hi.add_argument("--history", help="result store (default reports/history.sqlite)")
    rec = sub.add_parser(
        "record",
        help="record the result.json of run folders (and every one below them) in the history",
    )
    rec.add_argument("dirs", nargs="+", metavar="DIR", help="run folders to record")
    rec.add_argument("--history", help="result store (default reports/history.sqlite)")
    add_stability_parser(sub)
    add_trade_parser(sub)
    for name in ("run", "show", "validate", "converge", "stability", "trade"):
        add_limit_arguments(sub.choices[name])
    for name in ("run", "list", "validate"):
        sub.choices[name].add_argument(
            "--allow-reference-dir",
            action="append",
            default=[],
            metavar="DIR",
            help="a folder besides the case file's own that its reference files may lie in",
        )
    _fill_help(ap)
    args = ap.parse_args(argv)
    args.argv = list(argv) if argv is not None else sys.argv[1:]
    handlers = {
        "list": cmd_list,
        "run": cmd_run,
        "validate": cmd_validate,
        "report": cmd_report,
        "check": cmd_check,
        "history": cmd_history,
        "converge": cmd_converge,
        "show": cmd_show,
        "stability": cmd_stability,
        "trade": cmd_trade,
        "record": cmd_record,
    }
    env = limits_environment(args)
    if getattr(args, "allow_reference_dir", None):
        dirs = [os.environ.get(REFERENCE_DIRS_ENV, ""), *args.allow_reference_dir]
        env[REFERENCE_DIRS_ENV] = os.pathsep.join(d for d in dirs if d)
    saved_env = {k: os.environ.get(k) for k in env}
    saved_lattice = lattice_guard()
    os.environ.update(env)
    try:
        # every command's lattices bounded by the limits (list and show build scenes too)
        lattice_guard(lattice_limit(current_limits()))
        with stop_on_sigterm():
            return handlers[args.command](args)
    except (CaseError, ConfigError, EnvironmentFaultError) as err:
        print(f"landslide-vv: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # Ctrl-C or SIGTERM outside the places that handle it (run, validate's runs)
        print(
            f"landslide-vv {args.command}: interrupted; finished runs are kept in their folders "
            "(run the command again, with --resume where it has one, to continue)",
            file=sys.stderr,
        )
        return 130
    except sqlite3.Error as err:
        # an environment fault no handler caught: one line naming the path, no traceback
        history = getattr(args, "history", None) or default_history_path()
        print(f"landslide-vv: error: {describe_store_error(err, history)}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"landslide-vv: error: {describe_os_error(err)}", file=sys.stderr)
        return 2
    finally:
        lattice_guard(saved_lattice)  # the limits of this command end with it
        for key, value in saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


if __name__ == "__main__":
    sys.exit(main())
