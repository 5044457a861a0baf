"""Two-step particle shifting (paper Eq. 31 with erratum E6, §2.6; SPEC §1.11).

Applied once per time step after the RK4 update: each step classifies its particles (free
surface F_r, vicinity V_r, interior I_r; :mod:`solver.free_surface`) over its own neighbour set
and moves the movable ones by

``dr_i = -c U_max h dt sum_j [1 + R (W_ij/W(dx))^n] grad_i W_ij V_j``, ``c = 0.5``,

summed over ``r_ij < l_i`` in V_r and ``r_ij < 2h`` in I_r, ``dr_i = 0`` in F_r, capped at
``|dr_i| <= max_shift_dx dx``. Density and velocity are not corrected (SPEC §1.11).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .config import ConfigError
from .free_surface import (
    FREE_SURFACE,
    LAMBDA_FREE_SURFACE,
    LAMBDA_INTERIOR,
    detect_free_surface,
    free_surface_distance,
)
from .kernels import dw_over_r, separation, w
from .neighbours import Csr
from .particles import KIND_FLUID

# Relative margin on l_i^2: neighbours tied with the nearest free-surface particle (a lattice's
# symmetric shells) are all excluded, instead of round-off picking some of them.
TIE_MARGIN = 1e-9


@dataclass(frozen=True)
class ShiftingParameters:
    """Constants of Eq. 31 and of the detector (SPEC §1.12).

    ``anti_clustering`` and ``exponent`` are R and n of the bracket ``[1 + R (W/W(dx))^n]``;
    ``coefficient`` is the 0.5 of ``0.5 U_max h dt``; ``max_shift_dx`` caps |dr| in units of dx
    [choice]. ``literal_vicinity`` drops the leading 1 of the V_r bracket as the paper prints it
    (erratum E6, SPEC §7 item 5). The lambda thresholds are Marrone et al.'s.
    """

    anti_clustering: float = 0.24
    exponent: float = 4.0
    coefficient: float = 0.5
    max_shift_dx: float = 0.1
    literal_vicinity: bool = False
    lambda_free_surface: float = LAMBDA_FREE_SURFACE
    lambda_interior: float = LAMBDA_INTERIOR

    def __post_init__(self) -> None:
        numbers = {
            "anti_clustering": self.anti_clustering,
            "exponent": self.exponent,
            "coefficient": self.coefficient,
            "max_shift_dx": self.max_shift_dx,
            "lambda_free_surface": self.lambda_free_surface,
            "lambda_interior": self.lambda_interior,
        }
        for name, value in numbers.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"{name} must be finite, got {value!r}")
        if self.anti_clustering < 0.0:
            raise ConfigError(f"anti_clustering must be >= 0, got {self.anti_clustering}")
        for name in ("exponent", "coefficient", "max_shift_dx"):
            if not numbers[name] > 0.0:
                raise ConfigError(f"{name} must be > 0, got {numbers[name]}")
        if not isinstance(self.literal_vicinity, bool):
            raise ConfigError(f"literal_vicinity must be a bool, got {self.literal_vicinity!r}")
        if not 0.0 < self.lambda_free_surface < self.lambda_interior:
            raise ConfigError(
                f"lambda_free_surface must lie in (0, lambda_interior={self.lambda_interior}), "
                f"got {self.lambda_free_surface}"
            )


@dataclass(frozen=True)
class ShiftReport:
    """Per-call diagnostics: free-surface movable particles per step, max |dr|/dx, min lambda.

    ``min_lambda`` is over every particle classified in any step (NaN if none was).
    """

    n_free_surface: tuple[int, ...]
    max_shift_over_dx: float
    min_lambda: float


class ShiftCoefficients(NamedTuple):
    """Constants of one shifting call (Eq. 31): ``scale = c U_max h dt``; ``anti_clustering``
    and ``exponent`` are R and n; ``vicinity_lead`` is the leading term of the V_r bracket (1
    with erratum E6, 0 literal); ``cap`` the largest |dr| in metres."""

    scale: float
    anti_clustering: float
    exponent: float
    vicinity_lead: float
    cap: float


@njit(inline="always", fastmath=True, cache=True)
def _shift_sum(
    x: np.ndarray,
    y: np.ndarray,
    vol: np.ndarray,
    nl: Csr,
    member: np.ndarray,
    i: int,
    r2max: float,
    lead: float,
    c: ShiftCoefficients,
    inv_w_dx: float,
    h: float,
    fourth: bool,
) -> tuple[float, float]:
    """``sum_j [lead + R (W_ij/W(dx))^n] grad_i W_ij V_j`` over member neighbours closer than
    ``sqrt(r2max)`` (the sum of Eq. 31; R and n from ``c``), without a branch in the loop."""
    anti_clustering, exponent = c.anti_clustering, c.exponent
    gx = 0.0
    gy = 0.0
    for k in range(nl.start[i], nl.start[i + 1]):
        j = nl.index[k]
        rx, ry, r2 = separation(x, y, i, j)
        r = np.sqrt(r2)
        t = w(r, h) * inv_w_dx
        if fourth:
            t2 = t * t
            tn = t2 * t2
        else:
            tn = t**exponent
        bracket = lead + anti_clustering * tn
        fv = bracket * dw_over_r(r, h) * vol[j] * ((r2 < r2max) & (member[j] != 0))
        gx += rx * fv
        gy += ry * fv
    return gx, gy


@njit(parallel=True, fastmath=True, cache=True)
def shift_vectors(
    x: np.ndarray,
    y: np.ndarray,
    vol: np.ndarray,
    nl: Csr,
    movable: np.ndarray,
    member: np.ndarray,
    flag: np.ndarray,
    l_fs: np.ndarray,
    h: float,
    dx: float,
    c: ShiftCoefficients,
) -> tuple[np.ndarray, np.ndarray]:
    """Shift (dx_i, dy_i) of Eq. 31 for every movable particle; zero elsewhere.

    ``l_fs`` from :func:`free_surface_distance`; ``c`` the constants of the call. Member
    neighbours (physical and ghosts) enter the sum.
    """
    nstart = nl.start
    scale, anti_clustering, exponent, vicinity_lead, cap = c
    n_total = x.shape[0]
    sx = np.zeros(n_total)
    sy = np.zeros(n_total)
    support = 2.0 * h
    inv = 1.0 / w(dx, h)
    fourth = exponent == 4.0
    for i in prange(nstart.shape[0] - 1):
        if not movable[i] or flag[i] == FREE_SURFACE:
            continue
        vicinity = l_fs[i] < support
        r2max = l_fs[i] * l_fs[i] * (1.0 - TIE_MARGIN) if vicinity else support * support
        lead = vicinity_lead if vicinity else 1.0
        # a constant flag at each call: the default n = 4 as two squarings, so that the loop
        # vectorises (a general power is a scalar library call)
        if fourth:
            gx, gy = _shift_sum(x, y, vol, nl, member, i, r2max, lead, c, inv, h, True)
        else:
            gx, gy = _shift_sum(x, y, vol, nl, member, i, r2max, lead, c, inv, h, False)
        dxi = -scale * gx
        dyi = -scale * gy
        mag = np.sqrt(dxi * dxi + dyi * dyi)
        if mag > cap:
            dxi *= cap / mag
            dyi *= cap / mag
        sx[i] = dxi
        sy[i] = dyi
    return sx, sy


def shift_particles(
    x: np.ndarray,
    y: np.ndarray,
    vol: np.ndarray,
    kind: np.ndarray,
    nl: Csr,
    h: float,
    dx: float,
    dt: float,
    u_max: float,
    steps: Sequence[tuple[np.ndarray, np.ndarray]],
    params: ShiftingParameters,
) -> ShiftReport:
    """Apply the shifting steps in order, moving ``x, y`` in place (SPEC §1.11, §4.1 step 7).

    Each step is ``(movable_mask, member_mask)``: the two-step procedure is (G, G | S) then
    (W, W | G | S); a single-phase scene has one step. A later step sees the positions moved by
    an earlier one; within a step all shifts are computed before any particle moves. Ghosts
    (kind 1) never move. Every physical member is classified, not only the movable ones, so that
    e.g. the dry surface of a slide counts as free surface for the water next to it in step 2;
    ``n_free_surface`` counts the movable ones; the masks encode the phases of each step.
    Positions of periodic images (beyond ``len(nl.start) - 1``) and the neighbour list are
    left to the caller.
    """
    physical = np.asarray(kind) == KIND_FLUID
    n_fs: list[int] = []
    max_shift = 0.0
    min_lambda = math.inf
    scale = params.coefficient * u_max * h * dt
    lead = 0.0 if params.literal_vicinity else 1.0
    coefficients = ShiftCoefficients(
        scale, params.anti_clustering, params.exponent, lead, params.max_shift_dx * dx
    )
    nstart, nindex = nl.start, nl.index
    n_owned = len(nstart) - 1
    for movable_mask, member_mask in steps:
        member = np.ascontiguousarray(member_mask, dtype=np.bool_)
        movable = np.asarray(movable_mask, dtype=np.bool_) & physical
        classified = member & physical
        flag, lam = detect_free_surface(
            x,
            y,
            vol,
            classified,
            member,
            nstart,
            nindex,
            h,
            params.lambda_free_surface,
            params.lambda_interior,
        )
        l_fs = free_surface_distance(x, y, movable, member, flag, nstart, nindex, h)
        sx, sy = shift_vectors(x, y, vol, nl, movable, member, flag, l_fs, h, dx, coefficients)
        x += sx
        y += sy
        n_fs.append(int(np.count_nonzero(movable[:n_owned] & (flag[:n_owned] == FREE_SURFACE))))
        if sx.size:
            max_shift = max(max_shift, float(np.sqrt(np.max(sx * sx + sy * sy))) / dx)
        lam_c = lam[:n_owned][classified[:n_owned]]
        if lam_c.size:
            min_lambda = min(min_lambda, float(lam_c.min()))
    return ShiftReport(
        tuple(n_fs), max_shift, min_lambda if math.isfinite(min_lambda) else math.nan
    )
