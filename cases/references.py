"""Reference curves loaded with their provenance (docs/physics.md §5.0, §5.4, §5.5a).

Reference files live in the repository's ``reference_data/`` folder, described file by file in
``reference_data/PROVENANCE.md``. Files are read as they are; unit and frame conversions happen in
memory so that the stored numbers stay traceable to their public source.
"""

from __future__ import annotations

import csv
import io
import os
import re
import stat
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from cases.metrics import duplicate_mask

REFERENCE_DATA_ENV = "LANDSLIDE_VV_REFERENCE_DATA"

# SPEC §5.4: the digitiser's frame puts the gate face at x_m = 0.45; the case frame puts it at 0.
GRILLI_GATE_X_M = 0.45

_GRILLI_FILE = re.compile(
    r"slide_profile_t(?P<time>\d+(?:\.\d+)?)s(?P<variant>_sedInterFoam_variant)?"
)


# Bounds on a reference file (issue 18): the digitised curves are a few hundred rows and tens of
# kB; a file past these is refused before it is parsed (and one past the size before it is read).
MAX_REFERENCE_BYTES = 8_000_000
MAX_REFERENCE_ROWS = 100_000
# What an error message may quote from a file: short, name-like text only (never a line of a
# file that is not a CSV, such as /etc/passwd's "root:x:0:0:...").
_QUOTABLE = re.compile(r"[A-Za-z0-9_ .()\[\]%/+*#-]{1,40}")


def _quoted(text: str) -> str:
    """``text`` in quotes if it is short and name-like, else only its length."""
    return repr(text) if _QUOTABLE.fullmatch(text) else f"a value of {len(text)} character(s)"


def _header_text(header: list[str]) -> str:
    shown = [_quoted(name) for name in header[:12]]
    more = f", ... ({len(header)} in all)" if len(header) > 12 else ""
    return f"[{', '.join(shown)}{more}]"


class ReferenceDataError(ValueError):
    """A reference file or folder is missing or does not hold what the loader expects."""


@dataclass(frozen=True, eq=False)
class ReferenceCurve:
    """A digitised reference curve in case units and frame, with where it came from.

    ``x`` and ``y`` keep the file's row order (a folded front stays a walkable curve) and are
    read-only. ``dropped_lines`` are the file line numbers (header = line 1) of the exact duplicate
    rows that were removed.
    """

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    source: Path
    provenance: str
    x_col: str
    y_col: str
    x_units: str
    y_units: str
    dropped_lines: tuple[int, ...]

    @property
    def points(self) -> NDArray[np.float64]:
        """The curve as an (N, 2) array of (x, y) rows, as taken by ``metrics.curve_distance``."""
        return np.column_stack((self.x, self.y))


def reference_root() -> Path:
    """The folder holding the reference data (``reference_data/``, see PROVENANCE.md there).

    $LANDSLIDE_VV_REFERENCE_DATA overrides the default, which is the sibling of the ``cases``
    package, i.e. the checkout's ``reference_data/``.
    """
    override = os.environ.get(REFERENCE_DATA_ENV)
    if override:
        root = Path(override).expanduser()
        origin = f"${REFERENCE_DATA_ENV}"
    else:
        # the reference_data package (package data of an install, the folder of a checkout;
        # an editable install made before it was a package does not map it: its folder then)
        try:
            root = Path(str(resources.files("reference_data")))
        except ModuleNotFoundError:
            root = Path(__file__).resolve().parent.parent / "reference_data"
        origin = "the reference_data package"
    if not root.is_dir():
        raise ReferenceDataError(f"reference data folder {root} (from {origin}) does not exist")
    return root


def _read_rows(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header and (line number, fields) of every non-blank data row; the header is line 1."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise ReferenceDataError(f"{path}: file not found") from None
    except OSError as exc:
        raise ReferenceDataError(f"{path}: cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(info.st_mode):
        raise ReferenceDataError(
            f"{path}: not a regular file (a device, pipe, socket or folder); name a CSV file"
        )
    if info.st_size > MAX_REFERENCE_BYTES:
        raise ReferenceDataError(
            f"{path}: {info.st_size / 1e6:.1f} MB is above the reference file limit of "
            f"{MAX_REFERENCE_BYTES / 1e6:g} MB; thin the curve (a few thousand rows suffice)"
        )
    try:
        with path.open("rb") as handle:
            blob = handle.read(MAX_REFERENCE_BYTES + 1)  # bounded even if the file grew
        if len(blob) > MAX_REFERENCE_BYTES:
            raise ReferenceDataError(
                f"{path}: above the reference file limit of {MAX_REFERENCE_BYTES / 1e6:g} MB"
            )
        text = blob.decode("utf-8-sig")
        if "\0" in text:
            raise ReferenceDataError(f"{path}: holds NUL bytes; expected UTF-8 CSV text")
        reader = csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
        lines = []
        for row in reader:
            lines.append((reader.line_num, row))
            if len(lines) > MAX_REFERENCE_ROWS + 1:
                raise ReferenceDataError(
                    f"{path}: more than {MAX_REFERENCE_ROWS} data rows, the reference file "
                    "limit; thin the curve (a few thousand rows suffice)"
                )
    except OSError as exc:
        raise ReferenceDataError(f"{path}: cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ReferenceDataError(
            f"{path}: cannot be read as UTF-8 CSV text (byte {exc.start} is not UTF-8)"
        ) from None
    except csv.Error as exc:
        raise ReferenceDataError(f"{path}: cannot be read as CSV text ({exc})") from None
    lines = [(num, row) for num, row in lines if any(field.strip() for field in row)]
    if not lines:
        raise ReferenceDataError(f"{path}: file is empty; expected a header row and data rows")
    header = [name.strip() for name in lines[0][1]]
    rows = lines[1:]
    for num, row in rows:
        if len(row) != len(header):
            raise ReferenceDataError(
                f"{path}: line {num} has {len(row)} fields; expected {len(header)} as in the "
                f"header {_header_text(header)}"
            )
    return header, rows


def _numeric_column(
    path: Path, header: list[str], rows: list[tuple[int, list[str]]], col: str
) -> NDArray[np.float64]:
    if col not in header:
        raise ReferenceDataError(
            f"{path}: column {col!r} not found; the header has {_header_text(header)}"
        )
    index = header.index(col)
    values = np.empty(len(rows))
    for k, (num, row) in enumerate(rows):
        cell = row[index].strip()
        try:
            values[k] = float(cell)
        except ValueError:
            values[k] = np.nan
        if not np.isfinite(values[k]):
            what = "is empty" if not cell else f"holds {_quoted(cell)}"
            raise ReferenceDataError(
                f"{path}: line {num}, column {col!r} {what}; expected a finite number"
            )
    return values


def load_reference_csv(
    path: str | Path,
    *,
    x_col: str,
    y_col: str,
    x_scale: float = 1.0,
    y_scale: float = 1.0,
    x_offset: float = 0.0,
    y_offset: float = 0.0,
    drop_duplicates: bool = True,
    provenance: str = "",
    x_units: str = "",
    y_units: str = "",
) -> ReferenceCurve:
    """Load one (x, y) reference curve from a CSV file with a header row (docs/physics.md §5.0).

    Values are mapped as ``x = x_file * x_scale + x_offset`` (likewise y), so a frame shift is given
    in the converted units. With ``drop_duplicates`` exact repeats of an earlier (x, y) row are
    removed (SPEC §5.0), judged on the values as stored in the file. Any malformed content raises
    ``ReferenceDataError`` naming the file, the line and column, and what was expected; a curve
    needs at least 2 distinct rows.
    """
    for name, scale in (("x_scale", x_scale), ("y_scale", y_scale)):
        if not (np.isfinite(scale) and scale != 0.0):
            raise ValueError(f"{name} must be finite and non-zero, got {scale}")
    source = Path(path)
    header, rows = _read_rows(source)
    x_raw = _numeric_column(source, header, rows, x_col)
    y_raw = _numeric_column(source, header, rows, y_col)
    repeated = duplicate_mask(x_raw, y_raw) if drop_duplicates else np.zeros(len(rows), dtype=bool)
    kept = ~repeated
    if np.count_nonzero(kept) < 2:
        raise ReferenceDataError(
            f"{source}: {np.count_nonzero(kept)} distinct data row(s) in columns {x_col!r}, "
            f"{y_col!r}; expected at least 2"
        )
    x = x_raw[kept] * x_scale + x_offset
    y = y_raw[kept] * y_scale + y_offset
    x.setflags(write=False)
    y.setflags(write=False)
    return ReferenceCurve(
        x=x,
        y=y,
        source=source,
        provenance=provenance,
        x_col=x_col,
        y_col=y_col,
        x_units=x_units,
        y_units=y_units,
        dropped_lines=tuple(rows[k][0] for k in np.flatnonzero(repeated)),
    )


def grilli_profiles(root: str | Path | None = None) -> dict[str, ReferenceCurve]:
    """The digitised Grilli et al. (2017) slide-surface profiles in the case frame (SPEC §5.4).

    ``root`` is a reference-data folder (default ``reference_root()``). Keys are the times in the
    file names ("0", "0.02", ..., "0.62"), with "_sedInterFoam" appended for source B's variants;
    x is shifted to the gate frame (``x_gate = x_m - 0.45``), duplicates are dropped and the row
    order is kept.
    """
    base = Path(root) if root is not None else reference_root()
    folder = base / "grilli2017" / "slide_profiles"
    if not folder.is_dir():
        raise ReferenceDataError(f"{folder}: Grilli profile folder not found")
    matches = [(path, _GRILLI_FILE.fullmatch(path.stem)) for path in folder.glob("*.csv")]
    # Chronological order, each time's variant after its main profile, for readable reports.
    found = sorted(
        ((path, m) for path, m in matches if m is not None),
        key=lambda item: (float(item[1]["time"]), item[1]["variant"] is not None),
    )
    profiles: dict[str, ReferenceCurve] = {}
    for path, match in found:
        time = match["time"]
        if match["variant"]:
            label = f"{time}_sedInterFoam"
            origin = f"source B, SedFoam/sedInterFoam Grilli_shape_t{time}.csv"
        else:
            label = time
            origin = f"source A, puigmontella/NHWAVE Grilli_shape_t{time}.csv"
        profiles[label] = load_reference_csv(
            path,
            x_col="x_m",
            y_col="z_m",
            x_offset=-GRILLI_GATE_X_M,
            provenance=(
                f"Grilli et al. (2017) digitised slide profile at t = {time} s, {origin} "
                "(reference_data/PROVENANCE.md); x_gate = x_m - 0.45 (docs/physics.md §5.4)"
            ),
            x_units="m",
            y_units="m",
        )
    if not profiles:
        raise ReferenceDataError(f"{folder}: no slide_profile_t<T>s*.csv files found")
    return profiles
