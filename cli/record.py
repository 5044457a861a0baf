"""``landslide-vv record``: put the result.json of run folders into the history."""

from __future__ import annotations

import argparse
from typing import Any

from cases.faults import record_dir
from cli.common import add_history


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "record",
        help="record the result.json of run folders (and every one below them) in the history",
    )
    p.add_argument("dirs", nargs="+", metavar="DIR", help="run folders to record")
    add_history(p)
    return p


def run(args: argparse.Namespace) -> int:
    return record_dir(args.dirs, args.history)
