"""``landslide-vv validate``: the validation matrix of every case, its convergence studies and
default stability maps, the report, and a summary whose exit status gates the unexpected."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

from cases.case import Case
from cases.convergence import converge, format_study, plan_convergence
from cases.criteria import run_outcomes
from cases.declarative import load_case_file
from cases.errors import check_store, ensure_writable_dir
from cases.executor import execute, numba_thread_limit
from cases.faults import clear_interrupted, interrupted_validate
from cases.limits import add_limit_arguments
from cases.plan import RunOptions, RunRequest, plan_matrix
from cases.registry import CATALOGUE
from cases.stability import sweep_grids
from cases.store import default_history_path
from cli.common import (
    CASE_FILE_HELP,
    DEFAULT_SITE,
    add_checkpoint_arguments,
    add_force_and_quiet,
    add_history,
    add_reference_dirs,
    add_runs_folder,
    load_case,
    record_kept,
    run_options,
)
from cli.report import build_report


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("validate", help="run the validation matrix of every case and report")
    p.add_argument("--tier", default="standard")
    p.add_argument("--cases", nargs="*")
    p.add_argument("--case-file", action="append", default=[], metavar="PATH", help=CASE_FILE_HELP)
    add_runs_folder(p)
    p.add_argument("--site", default=str(DEFAULT_SITE))
    add_force_and_quiet(p)
    p.add_argument("--no-report", action="store_true")
    p.add_argument(
        "--no-stability", action="store_true", help="skip the default stability maps (smoke tier)"
    )
    add_history(p)
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes (numba threads per worker = cores / jobs)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the tasks on this dask.distributed scheduler (e.g. tcp://host:8786) instead "
        "of local processes; the workers must see the same --runs folder",
    )
    add_checkpoint_arguments(p)
    add_limit_arguments(p)
    add_reference_dirs(p)
    return p


def selected_cases(args: argparse.Namespace) -> list[Case]:
    """The cases to validate: case files by themselves unless --cases adds catalogue cases."""
    files = {load_case_file(path).name: path for path in args.case_file}
    names = [*(args.cases or ([] if files else CATALOGUE)), *files]
    return [load_case(name, files.get(name)) for name in names]


def plan(cases: list[Case], tier: str, runs: Path) -> list[RunRequest]:
    """Every case's validation matrix and the resolutions of its convergence study, in the
    folders where ``converge`` will look for them."""
    requests = []
    for case in cases:
        if tier not in case.tiers:
            print(f"{case.name}: no tier {tier!r}, skipped")
            continue
        requests += plan_matrix(case, tier, runs)
        dxs = case.spec.convergence.dx.get(tier)
        if dxs:
            requests += plan_convergence(case, dxs, tier=tier, runs_dir=runs).requests
    return requests


class _Progress:
    """Records each finished run, prints its line under the N/M counter (tqdm, with the
    overall ETA on stderr), and keeps what the summary and an interrupt need."""

    def __init__(self, requests: list[RunRequest], args: argparse.Namespace, runs: Path):
        from tqdm import tqdm

        self.requests, self.args, self.runs = requests, args, runs
        self.done: list[dict] = []
        self.finished: set[int] = set()
        self.n_unstable = 0
        self.bar = tqdm(
            total=len(requests), unit="run", desc="validate", file=sys.stderr, disable=args.quiet
        )

    def __call__(self, k: int, result: dict) -> None:
        record_kept(result, self.args.history, self.runs)
        self.n_unstable += result["status"] == "unstable"
        if result.get("failure"):
            print(f"{result['case']}: stopped: {result['failure']}", file=sys.stderr, flush=True)
        self.done.append(result)
        (outcome,) = run_outcomes([result])
        took = result.get("_reused") or f"{result['wall_s']:.1f} s"
        self.bar.update(1)
        self.bar.write(
            f"[{len(self.done)}/{len(self.requests)}] {result['case']} [{self.args.tier}] "
            f"dx={result['dx']:g} {result['variant']}: {result['status']}, {outcome.outcome} "
            f"({took})",
            file=sys.stdout,
        )
        self.finished.add(k)
        clear_interrupted(self.requests[k].out)


def studies(cases: list[Case], args: argparse.Namespace, runs: Path) -> None:
    """The convergence studies (from the runs just made) and the default stability maps (each
    case's grids at the smoke tier, in minutes)."""
    for case in cases:
        dxs = case.spec.convergence.dx.get(args.tier)
        if dxs:
            print(format_study(converge(case, dxs, tier=args.tier, runs_dir=runs)), flush=True)
    if args.no_stability:
        return
    for case in cases:
        grids = case.spec.stability.grids
        if grids:
            # quiet and without checkpoints: short runs, as --quiet as the rest of the summary
            options = RunOptions(force=args.force)
            points = sweep_grids(case, grids, tier="smoke", runs_dir=runs, options=options)
            counts = Counter(p.classification for p in points)
            print(
                f"{case.name}: stability map of {len(points)} point(s): "
                + ", ".join(f"{n} {c}" for c, n in sorted(counts.items())),
                flush=True,
            )


def run(args: argparse.Namespace) -> int:
    cases = selected_cases(args)
    runs = Path(args.runs)
    # the environment's faults before any computing (cases/errors.py)
    ensure_writable_dir(runs, "--runs DIR")
    check_store(args.history or default_history_path())
    requests = plan(cases, args.tier, runs)
    jobs = max(1, min(args.jobs, len(requests)))
    # on a cluster a run uses all of its worker's numba threads (0), set by NUMBA_NUM_THREADS;
    # a local worker takes at most NUMBA_NUM_THREADS threads: say what it gets
    threads = 0 if args.scheduler else max(1, (os.cpu_count() or 1) // jobs)
    threads = min(threads, numba_thread_limit()) if threads else 0
    options = run_options(args, threads=threads, out_flag="--runs DIR")
    progress = _Progress(requests, args, runs)
    started = time.time()
    try:
        execute(requests, options, jobs=jobs, scheduler=args.scheduler, done=progress)
    except KeyboardInterrupt:
        progress.bar.close()
        outs = [r.out for r in requests]
        return interrupted_validate(args.argv, outs, progress.finished, started, args.history)
    progress.bar.close()
    studies(cases, args, runs)
    if not args.no_report:
        print(f"report: {build_report(runs, args.site, args.history)}")
    where = (
        f"on the Dask cluster at {args.scheduler}"
        if args.scheduler
        else f"with {jobs} worker(s) x {threads} thread(s)"
    )
    print(
        f"validate: done, {len(requests)} run(s) {where}; "
        f"{progress.n_unstable} stopped by their stability checks, as recorded in their results"
    )
    summary, n_unexpected = validate_summary(progress.done)
    print(summary)
    return 1 if n_unexpected else 0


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
