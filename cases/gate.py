"""Regression gate: the latest results against self-references and experiment thresholds.

Two kinds of expectation, both keyed ``"case|tier|variant"``:

* **Self-references** (``self_reference.json`` of each case folder, :data:`SELF_REFERENCE_FILE`):
  the status and every metric of a blessed smoke run, each with a tolerance. They detect *any*
  change beyond the tolerance, in either direction, because at the smoke tier a change means
  the numerics changed; they move only through an explicit :func:`bless`.
* **Experiment thresholds** (``criteria.json`` of each case folder, :data:`CRITERIA_FILE`):
  acceptance bounds a metric must stay
  below (``max``) or above (``min``), e.g. the project's 1 % settling criterion. The variant
  part of the key may be ``*``; any of the three parts may be, so one entry covers a family.

:func:`check` turns both into a :class:`GateReport`; :func:`main_check` is the CLI's
``landslide-vv check``. Either file may also be given as one JSON file holding the entries
of several cases (``--self-reference FILE``, ``--thresholds FILE``); the default is the catalogue
folder, whose per-case files are read as one mapping and blessed back into their own folders.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import re
import sqlite3
import sys
from collections.abc import Collection, Iterable, Mapping
from contextlib import closing
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

from cases import store
from cases.convergence import band_verdict
from cases.harness import DEFAULT_RUNS
from cases.registry import CATALOGUE, CATALOGUE_DIR, case_folder_name
from solver.atomic_write import write_text_atomic

REPO_ROOT = Path(__file__).resolve().parent.parent
# package data of the reports package (its folder in a checkout)
SELF_REFERENCE_FILE = "self_reference.json"
CRITERIA_FILE = "criteria.json"
# the catalogue folder: the gate reads (and blesses) each case folder's own file
DEFAULT_SELF_REFERENCE = CATALOGUE_DIR
DEFAULT_THRESHOLDS = CATALOGUE_DIR

DEFAULT_REL_TOL = 1e-6
DEFAULT_ABS_TOL = 1e-9
# A blessed tolerance is this many times the measured run-to-run spread, and never below the
# floor, so a bit-reproducible solver still tolerates last-digit formatting differences.
SPREAD_FACTOR = 10.0
REL_TOL_FLOOR = 1e-9

# Worse is higher: a rise in rank is a regression, any other status change is a change.
STATUS_RANK = {"ok": 0, "warning": 1, "unstable": 2}

SELF_REFERENCE_NOTE = (
    "Self-references of the regression gate (landslide-vv check). Each 'case|tier|variant' "
    "entry holds the status ('_status') and every metric of the blessed run; a later run "
    "passes a metric when |value - value_ref| <= abs_tol + rel_tol * |value_ref|, a null "
    "(NaN) reference must stay NaN, and any status change fails. Entries change only through "
    "an explicit `landslide-vv check --bless`. Tolerances must sit above the solver's "
    "run-to-run spread on the blessing machine. Without a measurement bless uses rel_tol = "
    f"{DEFAULT_REL_TOL:g} and abs_tol = {DEFAULT_ABS_TOL:g}, only a starting point. Given two "
    "runs of the same inputs, bless(..., spread_from=(runs_a, runs_b)) (CLI: --spread-from "
    "DIR_A DIR_B) measures per metric the largest |a - b| / max(|a|, |b|) over the runs and "
    f"sets rel_tol = max({SPREAD_FACTOR:g} * measured spread, {REL_TOL_FLOOR:g}); the "
    "measured spread is recorded under _blessed.<tier>.spread."
)


# Keys -------------------------------------------------------------------------------------
def run_key(result: Mapping[str, Any]) -> str:
    """``"case|tier|variant"`` of a result dict."""
    return f"{result['case']}|{result['tier']}|{result['variant']}"


def _split_key(key: str, source: str) -> tuple[str, str, str]:
    parts = key.split("|")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"{source}: key {key!r} is not 'case|tier|variant'")
    return parts[0], parts[1], parts[2]


def _matches(pattern: str, key: str) -> bool:
    # maxsplit keeps a variant that itself contains "|" in one piece.
    return all(p in ("*", k) for p, k in zip(pattern.split("|"), key.split("|", 2), strict=True))


def latest_per_key(results: Iterable[Mapping[str, Any]]) -> dict[str, Mapping[str, Any]]:
    """The latest result (by ``started_utc``, later in the input on ties) per key."""
    best: dict[str, Mapping[str, Any]] = {}
    for result in results:
        key = run_key(result)
        old = best.get(key)
        if old is None or str(result.get("started_utc", "")) >= str(old.get("started_utc", "")):
            best[key] = result
    return best


def _number(value: Any) -> float | None:
    """A metric as a finite float, or None for NaN/None/infinite (result.json writes every
    non-finite value as null, so the gate treats them alike)."""
    if value is None or isinstance(value, bool) or not isinstance(value, int | float):
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _is_bound(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


# Files ------------------------------------------------------------------------------------
def validate_thresholds(data: Any, source: str = "thresholds") -> dict[str, Any]:
    """Check the shape of a thresholds mapping; ``ValueError`` names the offending key."""
    if not isinstance(data, dict):
        raise ValueError(f"{source}: expected a JSON object, got {type(data).__name__}")
    for key, entry in data.items():
        if key.startswith("_"):
            continue
        _split_key(key, source)
        if not isinstance(entry, dict) or not entry:
            raise ValueError(
                f"{source}: {key!r}: expected {{metric: {{'max'|'min': bound}}}}, got {entry!r}"
            )
        for metric, bound in entry.items():
            where = f"{source}: {key!r} metric {metric!r}"
            if not isinstance(bound, dict) or not bound or set(bound) - {"max", "min"}:
                raise ValueError(
                    f"{where}: expected {{'max': x}} and/or {{'min': x}}, got {bound!r}"
                )
            for side, value in bound.items():
                if not _is_bound(value):
                    raise ValueError(f"{where}: {side} must be a finite number, got {value!r}")
            if bound.get("min", -math.inf) > bound.get("max", math.inf):
                raise ValueError(f"{where}: min {bound['min']} > max {bound['max']}")
    return data


def validate_self_reference(data: Any, source: str = "self-reference") -> dict[str, Any]:
    """Check the shape of a self-reference mapping; ``ValueError`` names the offending key."""
    if not isinstance(data, dict):
        raise ValueError(f"{source}: expected a JSON object, got {type(data).__name__}")
    for key, entry in data.items():
        if key.startswith("_"):
            continue
        _split_key(key, source)
        if not isinstance(entry, dict):
            raise ValueError(f"{source}: {key!r}: expected an object of metrics, got {entry!r}")
        for metric, spec in entry.items():
            where = f"{source}: {key!r} metric {metric!r}"
            if metric == "_status":
                if not isinstance(spec, str):
                    raise ValueError(f"{where}: expected a status string, got {spec!r}")
                continue
            if not isinstance(spec, dict) or set(spec) != {"value", "rel_tol", "abs_tol"}:
                raise ValueError(
                    f"{where}: expected {{'value', 'rel_tol', 'abs_tol'}}, got {spec!r}"
                )
            if spec["value"] is not None and not _is_bound(spec["value"]):
                raise ValueError(
                    f"{where}: value must be a finite number or null, got {spec['value']!r}"
                )
            for tol in ("rel_tol", "abs_tol"):
                if not _is_bound(spec[tol]) or spec[tol] < 0:
                    raise ValueError(
                        f"{where}: {tol} must be a finite number >= 0, got {spec[tol]!r}"
                    )
    return data


def _load_json(path: Path) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None


def _load_book(path: Path, filename: str, validate: Any) -> dict[str, Any]:
    """One JSON file, or (``path`` a folder) every ``<case folder>/<filename>`` merged; an entry
    must belong to the case of the folder that holds it. Bookkeeping keys (``_...``) of the
    per-case files merge as dictionaries."""
    if not path.is_dir():
        return validate(_load_json(path), str(path))
    merged: dict[str, Any] = {}
    for file in sorted(path.glob(f"*/{filename}")):
        data = validate(_load_json(file), str(file))
        for key, value in data.items():
            if key.startswith("_"):
                merged[key] = {**merged.get(key, {}), **value} if isinstance(value, dict) else value
                continue
            case = _split_key(key, str(file))[0]
            if case_folder_name(case) != file.parent.name:
                raise ValueError(
                    f"{file}: entry {key!r} belongs to case {case!r}, whose folder is "
                    f"{case_folder_name(case)}/, not {file.parent.name}/"
                )
            merged[key] = value
    return merged


def load_thresholds(path: str | Path = DEFAULT_THRESHOLDS) -> dict[str, Any]:
    """The validated thresholds: one file, or every case folder's ``criteria.json``."""
    return _load_book(Path(path), CRITERIA_FILE, validate_thresholds)


def load_self_reference(path: str | Path = DEFAULT_SELF_REFERENCE) -> dict[str, Any]:
    """The validated self-references: one file (``FileNotFoundError`` if it was never blessed),
    or every case folder's ``self_reference.json``."""
    return _load_book(Path(path), SELF_REFERENCE_FILE, validate_self_reference)


def _write_json_atomic(path: Path, payload: Mapping[str, Any]) -> None:
    # atomic (solver.atomic_write): the gate never reads half a file, and a crash leaves the
    # previous reference in place; sorted keys keep a re-bless diff small
    write_text_atomic(path, json.dumps(payload, indent=2, sort_keys=True, allow_nan=False) + "\n")


# Spread and bless -------------------------------------------------------------------------
def measure_spread(
    results_a: Iterable[Mapping[str, Any]], results_b: Iterable[Mapping[str, Any]]
) -> dict[str, float]:
    """Per metric, the largest ``|a - b| / max(|a|, |b|)`` over the runs both sets share.

    Two NaN values agree (spread 0); NaN in one run only gives ``inf``, which :func:`bless`
    refuses, since no tolerance covers a metric that is not reproducible.
    """
    a, b = latest_per_key(results_a), latest_per_key(results_b)
    common = sorted(a.keys() & b.keys())
    if not common:
        raise ValueError("measure_spread: the two result sets share no case|tier|variant")
    spread: dict[str, float] = {}
    for key in common:
        ma, mb = a[key]["metrics"], b[key]["metrics"]
        for name in ma.keys() & mb.keys():
            va, vb = _number(ma[name]), _number(mb[name])
            if va is None or vb is None:
                diff = 0.0 if va is None and vb is None else math.inf
            else:
                scale = max(abs(va), abs(vb))
                diff = abs(va - vb) / scale if scale > 0 else 0.0
            spread[name] = max(spread.get(name, 0.0), diff)
    return dict(sorted(spread.items()))


def _reproducible_spread(
    results_a: Iterable[Mapping[str, Any]], results_b: Iterable[Mapping[str, Any]]
) -> dict[str, float]:
    """:func:`measure_spread`, refusing a metric that is NaN in one run only."""
    spread = measure_spread(results_a, results_b)
    unreproducible = sorted(m for m, s in spread.items() if not math.isfinite(s))
    if unreproducible:
        raise ValueError(
            f"bless: NaN in only one of the two spread runs for "
            f"{', '.join(unreproducible)}; cannot set a tolerance"
        )
    return spread


def bless(
    conn_or_runs: sqlite3.Connection | Iterable[Mapping[str, Any]],
    path: str | Path = DEFAULT_SELF_REFERENCE,
    *,
    tier: str = "smoke",
    rel_tol: float = DEFAULT_REL_TOL,
    abs_tol: float = DEFAULT_ABS_TOL,
    spread_from: tuple[Iterable[Mapping[str, Any]], Iterable[Mapping[str, Any]]] | None = None,
    cases: Collection[str] | None = None,
) -> dict[str, Any]:
    """Write the latest ``tier`` results as the new self-reference; returns what was written.

    ``conn_or_runs`` is a store connection (its latest runs at ``tier``) or result dicts.
    Entries of ``tier`` are replaced as a whole (a run no longer made stops being expected);
    entries of other tiers are kept. ``cases`` limits both to those cases: a case added to the
    catalogue is blessed without re-running (or re-tolerancing) the others. With
    ``spread_from`` each metric's ``rel_tol`` is ``max(SPREAD_FACTOR * spread, REL_TOL_FLOOR)``
    (metrics the spread runs lack keep ``rel_tol``), and the spread is recorded in the file.
    """
    if not (_is_bound(rel_tol) and rel_tol >= 0 and _is_bound(abs_tol) and abs_tol >= 0):
        raise ValueError(
            f"bless: tolerances must be finite and >= 0, got rel_tol={rel_tol}, abs_tol={abs_tol}"
        )
    if isinstance(conn_or_runs, sqlite3.Connection):
        runs = store.latest_runs(conn_or_runs, tier=tier)
    else:
        runs = [r for r in latest_per_key(conn_or_runs).values() if r["tier"] == tier]
    if cases is not None:
        runs = [r for r in runs if r["case"] in cases]
    if not runs:
        scope = f" of {', '.join(sorted(cases))}" if cases is not None else ""
        raise ValueError(f"bless: no {tier!r} results{scope} to bless")
    spread = _reproducible_spread(*spread_from) if spread_from is not None else None
    path = Path(path)
    old = load_self_reference(path) if path.exists() else {}

    def replaced(key: str) -> bool:
        case, key_tier = _split_key(key, str(path))[:2]
        return key_tier == tier and (cases is None or case in cases)

    doc: dict[str, Any] = {
        k: v for k, v in old.items() if not k.startswith("_") and not replaced(k)
    }
    for run in runs:
        entry: dict[str, Any] = {"_status": run["status"]}
        for name, value in run["metrics"].items():
            tol = (
                max(SPREAD_FACTOR * spread[name], REL_TOL_FLOOR)
                if spread is not None and name in spread
                else rel_tol
            )
            entry[name] = {"value": _number(value), "rel_tol": tol, "abs_tol": abs_tol}
        doc[run_key(run)] = entry
    blessed = dict(old.get("_blessed", {}))
    # one record per blessing scope, so a partial bless keeps the record of the full one
    scope = tier if cases is None else f"{tier}:{','.join(sorted(cases))}"
    blessed[scope] = {
        "utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "n_runs": len(runs),
        "git_commits": sorted({str(r.get("git_commit")) for r in runs}),
        "solver_fingerprints": sorted({str(r.get("solver_fingerprint")) for r in runs}),
        "rel_tol_default": rel_tol,
        "abs_tol": abs_tol,
        "spread": spread,
    }
    doc["_blessed"] = blessed
    doc["_note"] = SELF_REFERENCE_NOTE
    validate_self_reference(doc, str(path))
    if path.is_dir():
        touched = {_split_key(k, str(path))[0] for k in {*old, *doc} if not k.startswith("_")}
        _write_per_case(path, doc, touched if cases is None else touched & set(cases), scope)
    else:
        _write_json_atomic(path, doc)
    return doc


def _write_per_case(
    root: Path, doc: Mapping[str, Any], blessed_cases: set[str], scope: str
) -> None:
    """Each blessed case's entries into its own folder's file, with the blessing record of
    ``scope`` counting that case's runs (its earlier records are kept)."""
    missing = sorted(c for c in blessed_cases if not (root / case_folder_name(c)).is_dir())
    if missing:
        raise ValueError(f"bless: no case folder under {root} for {', '.join(missing)}")
    for case in sorted(blessed_cases):
        file = root / case_folder_name(case) / SELF_REFERENCE_FILE
        previous = load_self_reference(file) if file.exists() else {}
        entries = {
            k: v for k, v in doc.items() if not k.startswith("_") and k.startswith(f"{case}|")
        }
        record = {**doc["_blessed"][scope], "n_runs": len(entries)}
        own = {**previous.get("_blessed", {}), scope: record}
        _write_json_atomic(file, {**entries, "_blessed": own, "_note": SELF_REFERENCE_NOTE})


# Check ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GateRow:
    """One comparison: a metric or the status of one run against a reference or bound."""

    case: str
    tier: str
    variant: str
    metric: str
    reference: str
    value: str
    change_abs: float | None
    change_rel: float | None
    verdict: str
    ok: bool
    # regressed / improved / changed (beyond tolerance, no better side) / missing / new / ok
    kind: str = ""


KINDS = ("regressed", "improved", "changed", "missing", "new")
# metrics where a smaller magnitude is better (errors, deviations, defects): a change beyond
# tolerance is a regression when |value| grows, an improvement when it shrinks
LOWER_IS_BETTER = re.compile(
    r"(relerr|nrmse|rmse|_err|error|deviation|curve_dist|penetrations|deactivated)"
)


def _kind(row: GateRow) -> str:
    """Which of :data:`KINDS` a comparison falls in (``ok`` when it passed)."""
    v = row.verdict
    if v == "ok":
        return "ok"
    if v in ("missing", "metric missing"):
        return "missing"
    if v.startswith("new"):
        return "new"
    if v in ("status regressed", "became NaN") or v.startswith(("above", "below")):
        return "regressed"
    if v in ("NaN", "unstable"):
        return "regressed"
    if v == "status changed":
        better = STATUS_RANK.get(row.value, math.inf) < STATUS_RANK.get(row.reference, math.inf)
        return "improved" if better else "changed"
    if (
        v == "beyond tolerance"
        and row.change_abs is not None
        and LOWER_IS_BETTER.search(row.metric)
    ):
        # |value| grew when the change has the sign of the value (errors keep their sign)
        grew = row.change_abs * math.copysign(1.0, float(row.value)) > 0
        return "regressed" if grew else "improved"
    return "changed"


@dataclass
class GateReport:
    """Every comparison of one gate run; ``ok`` when none failed and at least one run was
    checked (a gate that saw no run has vouched for nothing)."""

    rows: list[GateRow] = field(default_factory=list)
    n_runs: int = 0
    # convergence studies whose observed orders were judged against their bands
    n_studies: int = 0

    @property
    def failures(self) -> list[GateRow]:
        """The rows that failed."""
        return [r for r in self.rows if not r.ok]

    @property
    def ok(self) -> bool:
        """True when no comparison failed and some run (or convergence study) was checked."""
        return not self.failures and (self.n_runs > 0 or self.n_studies > 0)

    def counts(self) -> dict[str, int]:
        """Rows per kind (regressed, improved, changed, missing, new)."""
        return {k: sum(r.kind == k for r in self.rows) for k in KINDS}

    def table(self, *, all_rows: bool = False) -> str:
        """Fixed-width text: a summary line, then the failed rows (every row if
        ``all_rows``)."""
        shown = self.rows if all_rows else [r for r in self.rows if r.kind != "ok"]
        head = (
            f"regression gate: {len(self.failures)} failure(s) in {len(self.rows)} "
            f"check(s) of {self.n_runs} run(s)"
        )
        counts = self.counts()
        head += "\n" + ", ".join(f"{n} {k}" for k, n in counts.items())
        if self.n_runs == 0:
            head += "\nno run to check (run `landslide-vv validate` first)"
        if not shown:
            return head
        # one block per kind, so regressions never hide among improvements or absent runs
        order = {k: i for i, k in enumerate((*KINDS, "ok"))}
        shown = sorted(shown, key=lambda r: order.get(r.kind, 9))
        header = (
            "kind",
            "case",
            "tier",
            "variant",
            "metric",
            "reference/bound",
            "value",
            "change",
            "change %",
            "verdict",
        )
        cells = [header] + [
            (
                r.kind + ("" if r.ok else " (fails)"),
                r.case,
                r.tier,
                r.variant,
                r.metric,
                r.reference,
                r.value,
                _fmt_change(r.change_abs),
                _fmt_percent(r.change_rel),
                r.verdict,
            )
            for r in shown
        ]
        widths = [max(len(row[i]) for row in cells) for i in range(len(header))]
        lines = [
            "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
            for row in cells
        ]
        lines.insert(1, "  ".join("-" * w for w in widths))
        return "\n".join([head, *lines])


def _fmt(value: float | None) -> str:
    return "NaN" if value is None else f"{value:.6g}"


def _fmt_change(value: float | None) -> str:
    return "" if value is None else f"{value:+.3g}"


def _fmt_percent(value: float | None) -> str:
    return "" if value is None else f"{100.0 * value:+.3g} %"


def _relative(diff: float, scale: float) -> float | None:
    return diff / abs(scale) if scale != 0 else None


def _compare_reference(
    key: str, run: Mapping[str, Any] | None, entry: Mapping[str, Any]
) -> list[GateRow]:
    case, tier, variant = _split_key(key, "self-reference")
    if run is None:
        return [
            GateRow(
                case, tier, variant, "(run)", "recorded", "missing", None, None, "missing", False
            )
        ]
    rows = []
    ref_status = entry.get("_status")
    if ref_status is not None:
        status = run["status"]
        worse = STATUS_RANK.get(status, math.inf) > STATUS_RANK.get(ref_status, math.inf)
        verdict = (
            "ok" if status == ref_status else "status regressed" if worse else "status changed"
        )
        rows.append(
            GateRow(
                case,
                tier,
                variant,
                "status",
                ref_status,
                status,
                None,
                None,
                verdict,
                status == ref_status,
            )
        )
    metrics = run["metrics"]
    for name, spec in entry.items():
        if name == "_status":
            continue
        ref = spec["value"]
        allowed = spec["abs_tol"] + spec["rel_tol"] * abs(ref or 0.0)
        ref_text = "NaN" if ref is None else f"{ref:.6g} +/- {allowed:.2g}"
        if name not in metrics:
            rows.append(_missing(case, tier, variant, name, ref_text))
            continue
        value = _number(metrics[name])
        diff = rel = None
        if ref is None or value is None:
            verdict = (
                "ok"
                if ref is None and value is None
                else "became NaN"
                if value is None
                else "no longer NaN"
            )
        else:
            diff = value - ref
            rel = _relative(diff, ref)
            verdict = "ok" if abs(diff) <= allowed else "beyond tolerance"
        rows.append(
            GateRow(
                case,
                tier,
                variant,
                name,
                ref_text,
                _fmt(value),
                diff,
                rel,
                verdict,
                verdict == "ok",
            )
        )
    return rows


def _compare_thresholds(run: Mapping[str, Any], thresholds: Mapping[str, Any]) -> list[GateRow]:
    case, tier, variant = run["case"], run["tier"], run["variant"]
    rows = []
    entries = [
        e
        for pattern, e in thresholds.items()
        if not pattern.startswith("_") and _matches(pattern, run_key(run))
    ]
    if entries and run["status"] == "unstable":
        # Metrics of a run its checks stopped describe a partial run; an acceptance bound
        # cannot count as met by it even if the numbers happen to be inside.
        rows.append(
            GateRow(
                case,
                tier,
                variant,
                "status",
                "not unstable",
                "unstable",
                None,
                None,
                "unstable",
                False,
            )
        )
    metrics = run["metrics"]
    for entry in entries:
        for name, bound in entry.items():
            for side in ("max", "min"):
                if side not in bound:
                    continue
                limit = float(bound[side])
                ref_text = f"{side} {limit:.6g}"
                if name not in metrics:
                    rows.append(_missing(case, tier, variant, name, ref_text))
                    continue
                value = _number(metrics[name])
                if value is None:
                    rows.append(
                        GateRow(
                            case, tier, variant, name, ref_text, "NaN", None, None, "NaN", False
                        )
                    )
                    continue
                diff = value - limit
                passed = diff <= 0 if side == "max" else diff >= 0
                verdict = "ok" if passed else f"{'above' if side == 'max' else 'below'} {side}"
                rows.append(
                    GateRow(
                        case,
                        tier,
                        variant,
                        name,
                        ref_text,
                        _fmt(value),
                        diff,
                        _relative(diff, limit),
                        verdict,
                        passed,
                    )
                )
    return rows


def _missing(case: str, tier: str, variant: str, name: str, ref_text: str) -> GateRow:
    """The failing row of a metric that the run does not report."""
    return GateRow(
        case, tier, variant, name, ref_text, "(absent)", None, None, "metric missing", False
    )


def check(
    latest: Iterable[Mapping[str, Any]],
    self_ref: Mapping[str, Any],
    thresholds: Mapping[str, Any],
    *,
    tier: str | None = None,
    cases: Collection[str] | None = None,
    require_all: bool = False,
) -> GateReport:
    """Compare results with self-references and thresholds.

    ``latest`` are result dicts (from :func:`cases.store.latest_runs` or result.json files;
    of several with one key the latest counts). ``tier`` restricts runs and references to
    one tier, so checking the smoke tier does not report standard references as missing;
    ``cases`` restricts both to those cases. Every row gets its kind (:data:`KINDS`).

    A reference whose run is absent is reported as "missing"; it fails only with
    ``require_all`` (a case that was not run this time has not regressed). A metric absent
    from a run that was made always fails (metric names are a contract). A run without a
    reference is reported as "new" and passes. Thresholds apply to the runs present. Any
    change of a self-referenced metric beyond its tolerance fails, improvement included (at
    the smoke tier it means the numerics changed: re-bless to accept it), but is labelled
    regressed, improved or changed.
    """
    validate_self_reference(self_ref)
    validate_thresholds(thresholds)
    runs = {
        k: r
        for k, r in latest_per_key(latest).items()
        if tier in (None, r["tier"]) and (cases is None or r["case"] in cases)
    }
    report = GateReport(n_runs=len(runs))
    refs = {
        key: entry
        for key, entry in sorted(self_ref.items())
        if not key.startswith("_")
        and tier in (None, _split_key(key, "self-reference")[1])
        and (cases is None or _split_key(key, "self-reference")[0] in cases)
    }
    for key, entry in refs.items():
        report.rows.extend(_compare_reference(key, runs.get(key), entry))
    # "new" only where the tier is self-referenced at all (standard runs have no entries)
    referenced_tiers = {_split_key(k, "self-reference")[1] for k in self_ref if k[0] != "_"}
    for key in sorted(runs):
        if key not in refs and runs[key]["tier"] in referenced_tiers:
            case, run_tier, variant = _split_key(key, "results")
            report.rows.append(
                GateRow(
                    case,
                    run_tier,
                    variant,
                    "(run)",
                    "none",
                    "present",
                    None,
                    None,
                    "new (no self-reference)",
                    True,
                )
            )
        report.rows.extend(_compare_thresholds(runs[key], thresholds))
    rows = []
    for row in report.rows:
        kind = _kind(row)
        ok = row.ok or (kind == "missing" and row.metric == "(run)" and not require_all)
        rows.append(replace(row, kind=kind, ok=ok))
    report.rows = rows
    return report


def convergence_rows(runs_dir: Path | None, tier: str | None) -> list[GateRow]:
    """Gate rows of every ``converge.json`` below ``runs_dir``
    (default ``reports/runs``) of ``tier``: one per metric with an expected band, judged
    against the band the case declares now (a band changed since the study ran applies)."""
    rows = []
    for path in sorted(Path(runs_dir or DEFAULT_RUNS).rglob("converge.json")):
        study = json.loads(path.read_text())
        if tier is not None and study.get("tier") != tier:
            continue
        case = CATALOGUE.get(study.get("case"))
        if case is not None and study.get("h_exponent", 1.0) != case.spec.convergence.h_exponent:
            continue  # a contrast study (converge --h-exponent), not the declared one
        expected = case.spec.convergence.expected_order if case is not None else {}
        for name, (lo, hi, _why) in expected.items():
            o = study.get("orders", {}).get(name)
            if o is None:
                continue
            verdict, reason = band_verdict(o.get("order"), o.get("pairwise", []), (lo, hi))
            finest = f", finest pair {o['pairwise'][-1]:.2f}" if o.get("pairwise") else ""
            order = o.get("order")
            rows.append(
                GateRow(
                    study["case"],
                    study["tier"],
                    f"converge:{study.get('variant', 'default')}",
                    f"order({name})",
                    f"[{lo:g}, {hi:g}]",
                    ("n/a" if order is None else f"{order:.2f}") + finest,
                    None,
                    None,
                    "order in band" if verdict == "pass" else reason,
                    verdict == "pass",
                    "ok" if verdict == "pass" else "regressed",
                )
            )
    return rows


# CLI --------------------------------------------------------------------------------------
def main_check(
    *,
    history: str | Path | None = None,
    tier: str = "smoke",
    do_bless: bool = False,
    thresholds_path: str | Path = DEFAULT_THRESHOLDS,
    self_reference_path: str | Path = DEFAULT_SELF_REFERENCE,
    runs_dir: str | Path | None = None,
    spread_from: tuple[str | Path, str | Path] | None = None,
    show_all: bool = False,
    out: TextIO | None = None,
    bless_cases: Collection[str] | None = None,
    cases: Collection[str] | None = None,
    require_all: bool = False,
) -> int:
    """``landslide-vv check``: 0 when the gate passes (or after blessing), 1 on a regression,
    2 when an input (store, reference or thresholds file) is unusable.

    ``runs_dir`` is first imported into the store, so results made before the store existed
    (or by a run that did not record) are gated too. The table goes to ``out`` (default
    stdout), errors to stderr.
    """
    out = sys.stdout if out is None else out
    try:
        with closing(store.open_store(history)) as conn:
            if runs_dir is not None:
                n_new = store.import_run_dirs(conn, runs_dir)
                print(f"imported {n_new} new run(s) from {runs_dir}", file=out)
            if do_bless:
                spread_runs = (
                    None
                    if spread_from is None
                    else (store.load_results(spread_from[0]), store.load_results(spread_from[1]))
                )
                doc = bless(
                    conn,
                    self_reference_path,
                    tier=tier,
                    spread_from=spread_runs,
                    cases=bless_cases,
                )
                scope = tier if bless_cases is None else f"{tier}:{','.join(sorted(bless_cases))}"
                n = doc["_blessed"][scope]["n_runs"]
                print(f"blessed {n} {tier} run(s) -> {self_reference_path}", file=out)
                return 0
            latest = store.latest_runs(conn, tier=tier)
        report = check(
            latest,
            load_self_reference(self_reference_path),
            load_thresholds(thresholds_path),
            tier=tier,
            cases=cases,
            require_all=require_all,
        )
    except FileNotFoundError as err:
        hint = (
            " (run `landslide-vv check --bless` to create it)"
            if Path(err.filename or "") == Path(self_reference_path)
            else ""
        )
        print(f"landslide-vv check: {err.filename}: no such file{hint}", file=sys.stderr)
        return 2
    except (ValueError, RuntimeError, sqlite3.Error) as err:
        print(f"landslide-vv check: {err}", file=sys.stderr)
        return 2
    study_rows = convergence_rows(Path(runs_dir) if runs_dir else None, tier)
    report.rows.extend(study_rows)
    report.n_studies = len({(r.case, r.variant) for r in study_rows})
    print(report.table(all_rows=show_all), file=out)
    return 0 if report.ok else 1
