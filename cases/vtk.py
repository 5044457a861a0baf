"""Particle snapshots as VTK PolyData (``.vtp``, XML, ASCII), readable by ParaView.

An observer: at each requested time it writes ``<prefix>_<k>.vtp`` with the fluid particles as
vertices and their velocity, density, pressure, phase and id as point data, plus a ``.pvd``
collection that ParaView opens as a time series.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from solver.atomic_write import write_text_atomic
from solver.simulation import Observer, ParticleView


def _data_array(name: str, values: np.ndarray, components: int = 1) -> str:
    kind = "Int64" if np.issubdtype(values.dtype, np.integer) else "Float64"
    body = " ".join(f"{v:.9g}" if kind == "Float64" else str(int(v)) for v in values.ravel())
    return (
        f'<DataArray type="{kind}" Name={quoteattr(name)} '
        f'NumberOfComponents="{components}" format="ascii">{body}</DataArray>'
    )


def write_vtp(path: Path, view: ParticleView) -> None:
    """One snapshot file (written through a temporary file and renamed)."""
    n = len(view.x)
    pts = np.column_stack([view.x, view.y, np.zeros(n)])
    vel = np.column_stack([view.u, view.v, np.zeros(n)])
    xml = (
        '<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">'
        f'<PolyData><Piece NumberOfPoints="{n}" NumberOfVerts="{n}">'
        f"<Points>{_data_array('points', pts, 3)}</Points>"
        "<Verts>"
        f"{_data_array('connectivity', np.arange(n, dtype=np.int64))}"
        f"{_data_array('offsets', np.arange(1, n + 1, dtype=np.int64))}"
        "</Verts><PointData>"
        f"{_data_array('velocity', vel, 3)}{_data_array('density', view.rho)}"
        f"{_data_array('pressure', view.p)}{_data_array('phase', view.phase.astype(np.int64))}"
        f"{_data_array('id', view.ids.astype(np.int64))}"
        "</PointData></Piece></PolyData></VTKFile>\n"
    )
    write_text_atomic(path, xml)


class VtkSnapshots(Observer):
    """Observer writing a ``.vtp`` per sample time and a ``.pvd`` index."""

    def __init__(self, times: np.ndarray, directory: Path, prefix: str = "particles") -> None:
        self.times = np.asarray(times, dtype=float)
        self.directory = Path(directory)
        self.prefix = prefix
        self.written: list[tuple[float, str]] = []

    def __call__(self, view: ParticleView) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        name = f"{self.prefix}_{len(self.written):05d}.vtp"
        write_vtp(self.directory / name, view)
        self.written.append((view.t, name))
        entries = "".join(
            f'<DataSet timestep="{t:.9g}" file={quoteattr(f)}/>' for t, f in self.written
        )
        pvd = (
            f'<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">'
            f"<Collection>{entries}</Collection></VTKFile>\n"
        )
        write_text_atomic(self.directory / f"{self.prefix}.pvd", pvd)

    def state(self) -> dict[str, Any]:
        # the files are on disk already; a resumed run numbers on and keeps them in the index
        return {"written": [[t, name] for t, name in self.written]}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.written = [(float(t), str(name)) for t, name in state["written"]]
