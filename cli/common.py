"""Options several commands share, the help lines and examples of every command, and the
translation of parsed options into the executor's :class:`cases.plan.RunOptions`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cases.case import Case, CaseError
from cases.declarative import load_case_file
from cases.errors import STORE_ERRORS, EnvironmentFaultError, describe_store_error
from cases.harness import DEFAULT_CHECKPOINT_EVERY_S, DEFAULT_RUNS
from cases.plan import RunOptions
from cases.registry import get_case
from cases.store import default_history_path, record_result

CASE_FILE_HELP = "a TOML case file (schema: cases/declarative.py); repeatable"
DEFAULT_SITE = DEFAULT_RUNS.parent / "site"

# Help lines of the options declared without one (filled in by fill_help), by destination;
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
    "warm": "landslide-vv warm",
}


def fill_help(ap: argparse.ArgumentParser) -> None:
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


def add_case_options(parser: argparse.ArgumentParser, *, tier: str | None) -> None:
    """``--tier`` (default ``tier``), ``--dx``, ``--variant`` and ``--set``: which run."""
    parser.add_argument("--tier", default=tier)
    parser.add_argument("--dx", type=float)
    parser.add_argument("--variant")
    add_sets(parser)


def add_sets(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")


def add_runs_folder(parser: argparse.ArgumentParser, help_text: str | None = None) -> None:
    """``--out`` (old name ``--runs``): the runs folder a study writes under."""
    parser.add_argument("--out", "--runs", dest="runs", default=str(DEFAULT_RUNS), help=help_text)


def add_force_and_quiet(parser: argparse.ArgumentParser, force_help: str | None = None) -> None:
    """``--force`` (recompute) and ``--quiet`` (no progress), as every command that runs has."""
    parser.add_argument("--force", action="store_true", help=force_help)
    parser.add_argument("--quiet", action="store_true")


def add_history(parser: argparse.ArgumentParser, help_text: str | None = None) -> None:
    parser.add_argument(
        "--history", help=help_text or "result store (default reports/history.sqlite)"
    )


def add_reference_dirs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--allow-reference-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="a folder besides the case file's own that its reference files may lie in",
    )


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (value >= 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expects seconds >= 0 (0: never), got {text!r}")
    return value


def add_checkpoint_arguments(parser: argparse.ArgumentParser) -> None:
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


def run_options(args: argparse.Namespace, **overrides: Any) -> RunOptions:
    """The executor's options from the parsed ones a command has (--force, --quiet,
    --resume, --checkpoint-every, --vtk); ``overrides`` set the rest (threads, out_flag)."""
    found = {
        "force": getattr(args, "force", False),
        "progress": not getattr(args, "quiet", False),
        "resume": getattr(args, "resume", False),
        "checkpoint_every_s": getattr(args, "checkpoint_every", DEFAULT_CHECKPOINT_EVERY_S),
        "vtk_every": getattr(args, "vtk", None),
    }
    return RunOptions(**{**found, **overrides})


def load_case(name: str | None, case_file: str | None) -> Case:
    """The case a --case-file declares, else the catalogue case called ``name``."""
    if case_file:
        return load_case_file(case_file)
    if name is None:
        raise CaseError("name a catalogue case or give --case-file PATH")
    return get_case(name)


def history_path(args: argparse.Namespace) -> Path:
    """The result store a command's --history names, else the default one."""
    return Path(args.history) if args.history else default_history_path()


def record_kept(result: dict, history: str | None, runs: Path) -> None:
    """Record a run whose result.json is written; a store fault says how to record it later."""
    try:
        record_result(result, history)
    except STORE_ERRORS as err:
        raise EnvironmentFaultError(
            f"{describe_store_error(err, history or default_history_path())}. The results so "
            f"far are kept in their run folders under {runs}; once the store is fixed, record "
            f"them with: landslide-vv record {runs}"
        ) from None
