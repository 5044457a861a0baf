"""Observers that record what the metrics need: pressure probes and particle snapshots.

A pressure probe Shepard-interpolates the fluid pressures at a point (SPEC §5.0). When given an
exact field it also interpolates that field, evaluated at the same particles with the same
weights, so that the metric compares solver and reference sampled identically (SPEC §5.1).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pandas as pd

from solver.interpolation import apply_weights, shepard_weights, surface_height
from solver.simulation import Observer, ParticleView

ExactField = Callable[[np.ndarray], np.ndarray]


def sample_times(t_end: float, dt: float) -> np.ndarray:
    """``0, dt, ..., n dt`` with ``n = round(t_end / dt)``: the times a series is sampled at."""
    n = int(round(t_end / dt))
    return np.linspace(0.0, n * dt, n + 1)


class PressureProbes(Observer):
    """Pressure at named points, at ``times``, with the identically sampled reference."""

    def __init__(
        self,
        points: Mapping[str, tuple[float, float]],
        times: np.ndarray,
        exact: ExactField | None = None,
    ) -> None:
        self.names = list(points)
        self.points = np.array([points[k] for k in self.names], dtype=float)
        self.times = np.asarray(times, dtype=float)
        self.exact = exact
        self.t: list[float] = []
        self.p: list[np.ndarray] = []
        self.p_ref: list[np.ndarray] = []

    def __call__(self, view: ParticleView) -> None:
        weights = shepard_weights(self.points, view.x, view.y, view.vol, view.h)
        self.t.append(view.t)
        self.p.append(apply_weights(weights, view.p))
        if self.exact is not None:
            exact = self.exact(np.column_stack([view.x, view.y]))
            self.p_ref.append(apply_weights(weights, exact))

    def state(self) -> dict[str, Any]:
        k = len(self.names)
        return {
            "t": np.array(self.t, dtype=float),
            "p": np.array(self.p, dtype=float).reshape(len(self.p), k),
            "p_ref": np.array(self.p_ref, dtype=float).reshape(len(self.p_ref), k),
        }

    def restore(self, state: Mapping[str, Any]) -> None:
        self.t = [float(t) for t in state["t"]]
        self.p, self.p_ref = list(state["p"]), list(state["p_ref"])

    def frame(self) -> pd.DataFrame:
        """Columns ``t_s``, ``p_<probe>_pa`` and, with a reference, ``p_ref_<probe>_pa``."""
        data: dict[str, np.ndarray] = {"t_s": np.array(self.t)}
        p = np.array(self.p).reshape(len(self.t), len(self.names))
        for k, name in enumerate(self.names):
            data[f"p_{name}_pa"] = p[:, k]
        if self.p_ref:
            pr = np.array(self.p_ref).reshape(len(self.t), len(self.names))
            for k, name in enumerate(self.names):
                data[f"p_ref_{name}_pa"] = pr[:, k]
        return pd.DataFrame(data)


class Snapshots(Observer):
    """Every fluid particle's position, velocity, density, pressure, phase, viscosity and
    effective pressure at ``times``."""

    def __init__(self, times: np.ndarray) -> None:
        self.times = np.asarray(times, dtype=float)
        self.frames: dict[float, pd.DataFrame] = {}

    def __call__(self, view: ParticleView) -> None:
        self.frames[view.t] = pd.DataFrame(
            {
                "id": view.ids,
                "x_m": view.x,
                "y_m": view.y,
                "u_m_s": view.u,
                "v_m_s": view.v,
                "rho_kg_m3": view.rho,
                "p_pa": view.p,
                "phase": view.phase,
                "eta_pa_s": view.eta,
                "pe_pa": view.pe,
                "phi_p": view.phi_p,
                "phi_s": view.phi_s,
                "rho_w_kg_m3": view.rho_w,
            }
        )

    def last(self) -> pd.DataFrame | None:
        return self.frames[max(self.frames)] if self.frames else None

    def state(self) -> dict[str, Any]:
        # the frames stacked, column by column (each keeps its dtype), with their lengths
        frames = list(self.frames.values())
        columns = list(frames[0].columns) if frames else []
        out: dict[str, Any] = {
            "t": np.array(list(self.frames), dtype=float),
            "rows": np.array([len(f) for f in frames], dtype=np.int64),
            "columns": columns,
        }
        out.update({f"col.{c}": np.concatenate([f[c].to_numpy() for f in frames]) for c in columns})
        return out

    def restore(self, state: Mapping[str, Any]) -> None:
        ends = np.cumsum(state["rows"])
        self.frames = {
            float(t): pd.DataFrame({c: state[f"col.{c}"][end - n : end] for c in state["columns"]})
            for t, n, end in zip(state["t"], state["rows"], ends, strict=True)
        }


class WaveGauges(Observer):
    """Free-surface elevation ``eta = y(sum W V = 1/2) - still_level`` at gauge positions.

    One implementation for every case with a water surface (SPEC §5.0): the kernel sum over
    the particles of the chosen phases, sampled on the gauge's vertical line.
    """

    def __init__(
        self,
        gauges: Mapping[str, float],
        times: np.ndarray,
        still_level: float,
        search: tuple[float, float],
        resolution: float,
        phases: tuple[int, ...] | None = None,
    ) -> None:
        self.names = list(gauges)
        self.x = np.array([gauges[k] for k in self.names], dtype=float)
        self.times = np.asarray(times, dtype=float)
        self.still_level = still_level
        self.search = search
        self.resolution = resolution
        self.phases = phases
        self.t: list[float] = []
        self.eta: list[list[float]] = []

    def __call__(self, view: ParticleView) -> None:
        sel = (
            np.ones(len(view.x), bool) if self.phases is None else np.isin(view.phase, self.phases)
        )
        x, y, vol = view.x[sel], view.y[sel], view.vol[sel]
        self.t.append(view.t)
        self.eta.append(
            [
                surface_height(xg, x, y, vol, view.h, *self.search, self.resolution)
                - self.still_level
                for xg in self.x
            ]
        )

    def state(self) -> dict[str, Any]:
        eta = np.array(self.eta, dtype=float).reshape(len(self.t), len(self.names))
        return {"t": np.array(self.t, dtype=float), "eta": eta}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.t = [float(t) for t in state["t"]]
        self.eta = [[float(e) for e in row] for row in state["eta"]]

    def frame(self) -> pd.DataFrame:
        """Columns ``t_s`` and ``eta_<gauge>_m``."""
        eta = np.array(self.eta, dtype=float).reshape(len(self.t), len(self.names))
        data = {"t_s": np.array(self.t)}
        data.update({f"eta_{n}_m": eta[:, k] for k, n in enumerate(self.names)})
        return pd.DataFrame(data)


class ModeAmplitude(Observer):
    """Lagrangian amplitude of one horizontal mode of the vertical displacement.

    ``A(t) = sum_j m_j (y_j(t) - y_j(0)) cos(k x_j(0)) / sum_j m_j cos^2(k x_j(0))``: in the
    linear regime it is proportional to the interface amplitude of that mode, while motions
    uniform in x (the start-up compression) project to zero over whole periods.
    """

    def __init__(self, k: float, times: np.ndarray) -> None:
        self.k = k
        self.times = np.asarray(times, dtype=float)
        self.t: list[float] = []
        self.a: list[float] = []
        self._ref: pd.DataFrame | None = None

    def __call__(self, view: ParticleView) -> None:
        now = pd.DataFrame({"y": view.y, "m": view.mass}, index=view.ids)
        if self._ref is None:
            self._ref = pd.DataFrame({"x0": view.x, "y0": view.y}, index=view.ids)
        ref = self._ref.loc[self._ref.index.intersection(now.index)]
        cur = now.loc[ref.index]
        c = np.cos(self.k * ref["x0"].to_numpy())
        m = cur["m"].to_numpy()
        self.t.append(view.t)
        self.a.append(
            float(np.sum(m * (cur["y"].to_numpy() - ref["y0"].to_numpy()) * c) / np.sum(m * c * c))
        )

    def state(self) -> dict[str, Any]:
        out: dict[str, Any] = {"t": np.array(self.t, dtype=float), "a": np.array(self.a)}
        if self._ref is not None:
            out["ref_ids"] = self._ref.index.to_numpy()
            out["ref_x0"], out["ref_y0"] = self._ref["x0"].to_numpy(), self._ref["y0"].to_numpy()
        return out

    def restore(self, state: Mapping[str, Any]) -> None:
        self.t = [float(t) for t in state["t"]]
        self.a = [float(a) for a in state["a"]]
        if "ref_ids" in state:
            self._ref = pd.DataFrame(
                {"x0": state["ref_x0"], "y0": state["ref_y0"]}, index=state["ref_ids"]
            )

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame({"t_s": self.t, "mode_amplitude_m": self.a})


class SlideProfiles(Observer):
    """Upper surface Y(x) of the granular mass at ``times`` on vertical lines ``x`` (SPEC §5.0).

    The same kernel-sum level 1/2 as the gauges, over the granular phases only; where no grain
    is present the profile is the bed ``bed(x)``. ``extent`` also records, at every sample, the
    front (largest x) and tail (smallest x) of the grains and their largest speed.
    """

    def __init__(
        self,
        x: np.ndarray,
        times: np.ndarray,
        phases: tuple[int, ...],
        bed: Callable[[np.ndarray], np.ndarray],
        y_range: tuple[float, float],
        resolution: float,
        every: np.ndarray,
    ) -> None:
        self.x = np.asarray(x, dtype=float)
        self.profile_times = np.asarray(times, dtype=float)
        self.times = np.union1d(self.profile_times, np.asarray(every, dtype=float))
        self.phases, self.bed, self.y_range, self.resolution = phases, bed, y_range, resolution
        self.profiles: dict[float, np.ndarray] = {}
        self.extent: list[dict[str, float]] = []

    def __call__(self, view: ParticleView) -> None:
        sel = np.isin(view.phase, self.phases)
        x, y, vol = view.x[sel], view.y[sel], view.vol[sel]
        if len(x):
            self.extent.append(
                {
                    "t_s": view.t,
                    "front_x_m": float(x.max()),
                    "tail_x_m": float(x.min()),
                    "max_speed_m_s": float(np.hypot(view.u[sel], view.v[sel]).max()),
                }
            )
        if not np.any(np.abs(self.profile_times - view.t) <= 1e-9):
            return
        bed = self.bed(self.x)
        top = np.array(
            [surface_height(xk, x, y, vol, view.h, *self.y_range, self.resolution) for xk in self.x]
        )
        self.profiles[view.t] = np.where(np.isfinite(top) & (top > bed), top, bed)

    def state(self) -> dict[str, Any]:
        return {
            "profile_t": np.array(list(self.profiles), dtype=float),
            "profiles": np.array(list(self.profiles.values()), dtype=float).reshape(
                len(self.profiles), len(self.x)
            ),
            "extent": self.extent,
        }

    def restore(self, state: Mapping[str, Any]) -> None:
        self.profiles = {
            float(t): row.copy()
            for t, row in zip(state["profile_t"], state["profiles"], strict=True)
        }
        self.extent = [dict(row) for row in state["extent"]]

    def frame(self) -> pd.DataFrame:
        """Columns ``x_m``, ``bed_m`` and ``y_t<T>_m`` per recorded time."""
        data = {"x_m": self.x, "bed_m": self.bed(self.x)}
        data.update({f"y_t{t:.4g}_m": y for t, y in sorted(self.profiles.items())})
        return pd.DataFrame(data)

    def extent_frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.extent, columns=["t_s", "front_x_m", "tail_x_m", "max_speed_m_s"])


class SurfaceProfile(Observer):
    """The top of the particles of ``phases`` on vertical lines ``x`` at one ``time``: the same
    kernel-sum level 1/2 as the gauges, searched over ``y_range``; NaN where none is found."""

    def __init__(
        self,
        name: str,
        x: np.ndarray,
        time: float,
        phases: tuple[int, ...],
        y_range: tuple[float, float],
        resolution: float,
    ) -> None:
        self.name = name
        self.x = np.asarray(x, dtype=float)
        self.times = np.array([time], dtype=float)
        self.phases, self.y_range, self.resolution = phases, y_range, resolution
        self.y: np.ndarray | None = None

    def __call__(self, view: ParticleView) -> None:
        sel = np.isin(view.phase, self.phases)
        x, y, vol = view.x[sel], view.y[sel], view.vol[sel]
        self.y = np.array(
            [surface_height(xk, x, y, vol, view.h, *self.y_range, self.resolution) for xk in self.x]
        )

    def state(self) -> dict[str, Any]:
        return {} if self.y is None else {"y": self.y}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.y = np.asarray(state["y"], dtype=float) if "y" in state else None


def contiguous_front(x: np.ndarray, direction: int, gap: float) -> float:
    """The furthest position along ``direction`` (+1 or -1) of a set of particle abscissae that
    is reached from their median without a gap wider than ``gap``: particles thrown ahead of
    the mass, out of its kernel reach, are not its front."""
    if len(x) == 0:
        return math.nan
    s = np.sort(direction * np.asarray(x, dtype=float))
    start = len(s) // 2
    breaks = np.flatnonzero(np.diff(s[start:]) > gap)
    end = start + (breaks[0] if len(breaks) else len(s) - 1 - start)
    return float(direction * s[end])


class Runout(Observer):
    """The contiguous front (:func:`contiguous_front`) of one phase at the sample ``times``,
    with a gap of one kernel support."""

    def __init__(self, name: str, phase: int, direction: int, times: np.ndarray) -> None:
        self.name, self.phase, self.direction = name, phase, direction
        self.times = np.asarray(times, dtype=float)
        self.t: list[float] = []
        self.front: list[float] = []

    def __call__(self, view: ParticleView) -> None:
        self.t.append(view.t)
        x = view.x[view.phase == self.phase]
        self.front.append(contiguous_front(x, self.direction, 2.0 * view.h))

    def state(self) -> dict[str, Any]:
        return {"t": np.array(self.t, dtype=float), "front": np.array(self.front, dtype=float)}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.t = [float(t) for t in state["t"]]
        self.front = [float(f) for f in state["front"]]
