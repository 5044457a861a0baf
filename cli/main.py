"""The ``landslide-vv`` command: list, run, validate, report."""

from __future__ import annotations

import argparse
import os
import sqlite3
import sys
from collections.abc import Iterator
from contextlib import contextmanager

from cases.case import CaseError
from cases.declarative import REFERENCE_DIRS_ENV
from cases.errors import EnvironmentFaultError, describe_os_error, describe_store_error
from cases.faults import stop_on_sigterm
from cases.limits import current_limits, lattice_guard, lattice_limit, limits_environment
from cases.store import default_history_path
from cli import (
    check,
    converge,
    history,
    record,
    report,
    run,
    show,
    stability,
    trade,
    validate,
    warm,
)
from cli import list as list_command
from cli.common import fill_help
from solver.config import ConfigError

# The commands in the order `landslide-vv --help` lists them; each module has add_parser and run.
COMMANDS = (
    list_command,
    run,
    show,
    validate,
    converge,
    report,
    check,
    history,
    record,
    stability,
    trade,
    warm,
)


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


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command, each option with a help line."""
    ap = argparse.ArgumentParser(prog="landslide-vv", description=__doc__)
    ap.add_argument("--version", action=_Version, help="print the version and commit, and exit")
    sub = ap.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub).set_defaults(handler=command.run)
    fill_help(ap)
    return ap


@contextmanager
def command_environment(args: argparse.Namespace) -> Iterator[None]:
    """The limits and reference folders the options ask for, as environment variables (which
    worker processes inherit) and as this process's lattice guard, for the command's time."""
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
        yield
    finally:
        lattice_guard(saved_lattice)  # the limits of this command end with it
        for key, value in saved_env.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = list(argv) if argv is not None else sys.argv[1:]
    try:
        with command_environment(args), stop_on_sigterm():
            return args.handler(args)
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
        history_path = getattr(args, "history", None) or default_history_path()
        print(f"landslide-vv: error: {describe_store_error(err, history_path)}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"landslide-vv: error: {describe_os_error(err)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
