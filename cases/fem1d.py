"""1-D finite-element references with scikit-fem (P2 elements) for docs/physics.md §6.2 and §6.6.

* :func:`two_layer_poiseuille_transient` — two-layer body-force Poiseuille start-up (SPEC §6.2),
  ``rho(y) u_t = (mu(y) u_y)_y + rho(y) F``, Crank–Nicolson in time.
* :func:`mu_i_incline_transient` — start-up of a regularised mu(I) layer (a :class:`MuILayer`)
  down an incline (docs/physics.md §6.6), ``rho u_t = (eta(|u_z|, p(z)) u_z)_z + rho g sin(theta)``,
  BDF2 + Newton.
* :func:`observed_order` — runs either reference at n, 2n, 4n elements (dt halved with h by
  default) and returns the observed order of the successive differences.

The mesh, the P2 basis and the Gauss quadrature come from scikit-fem (``MeshLine``,
``ElementLineP2``, ``Basis``). The forms are assembled here with numpy from skfem's basis values:
the mu(I) reference re-assembles its tangent several thousand times, and the generic ``asm``
costs ~1 ms per call where this costs ~50 us. Both solvers return an :class:`FEProfiles`,
which evaluates the P2 solution exactly at arbitrary points (``CellBasis.probes``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_banded
from skfem import Basis, CellBasis, ElementLineP2, MeshLine

from cases.analytic import mu_i_viscosity

FloatArray = NDArray[np.float64]

# Lower and upper bandwidth of a P2 matrix on a 1-D mesh with DOFs numbered by position.
_BANDS = (2, 2)


class _LineP2:
    """P2 space on a 1-D mesh: skfem basis and quadrature, DOFs renumbered by position.

    With position numbering every element couples DOFs ``2e, 2e+1, 2e+2``, so the assembled
    matrices are pentadiagonal and are kept in LAPACK band storage for ``solve_banded``.
    """

    def __init__(self, nodes: FloatArray) -> None:
        self.basis = Basis(MeshLine(nodes), ElementLineP2())
        self.order = np.argsort(self.basis.doflocs[0], kind="stable")
        rank = np.empty_like(self.order)
        rank[self.order] = np.arange(self.order.size)
        self.rows = rank[self.basis.element_dofs]
        self.phi = np.array([np.asarray(b[0]) for b in self.basis.basis])
        self.dphi = np.array([b[0].grad[0] for b in self.basis.basis])
        self.dx = self.basis.dx
        self.size = self.basis.N
        self.points = np.asarray(self.basis.global_coordinates())[0]

    def values(self, u: FloatArray) -> FloatArray:
        """``u`` at the quadrature points, shape (elements, points)."""
        return np.einsum("ie,ieq->eq", u[self.rows], self.phi)

    def gradient(self, u: FloatArray) -> FloatArray:
        """``du/dz`` at the quadrature points."""
        return np.einsum("ie,ieq->eq", u[self.rows], self.dphi)

    def integrate(self, f: FloatArray | float, g: FloatArray | float) -> FloatArray:
        """Load vector ``int (f v + g v_z) dz`` for all basis functions v."""
        local = np.einsum("ieq,eq->ie", self.phi, f * self.dx)
        local += np.einsum("ieq,eq->ie", self.dphi, g * self.dx)
        return np.bincount(self.rows.ravel(), local.ravel(), minlength=self.size)

    def banded(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """Band storage of ``int (a u v + b u_z v_z) dz`` (LAPACK ``ab[2 + i - j, j]``)."""
        local = np.einsum("ieq,jeq,eq->ije", self.phi, self.phi, a * self.dx)
        local += np.einsum("ieq,jeq,eq->ije", self.dphi, self.dphi, b * self.dx)
        band_row = _BANDS[1] + self.rows[:, None, :] - self.rows[None, :, :]
        column = np.broadcast_to(self.rows[None, :, :], band_row.shape)
        flat = np.bincount(
            (band_row * self.size + column).ravel(), local.ravel(), minlength=5 * self.size
        )
        return flat.reshape(5, self.size)

    def profiles(self, times: FloatArray, states: list[FloatArray], iterations: int) -> FEProfiles:
        """Wrap position-numbered states as skfem-numbered :class:`FEProfiles`."""
        dofs = np.empty((len(states), self.size))
        dofs[:, self.order] = np.array(states)
        return FEProfiles(basis=self.basis, times=times, dofs=dofs, newton_iterations=iterations)


@dataclass(frozen=True)
class FEProfiles:
    """P2 finite-element solution at the requested times.

    ``dofs[k]`` holds the skfem DOF values at ``times[k]``; calling the object with positions
    returns an array of shape ``(len(times), len(positions))``. ``newton_iterations`` is the
    largest number of Newton iterations any time step needed (0 for the linear problem).
    """

    basis: CellBasis
    times: FloatArray
    dofs: FloatArray
    newton_iterations: int = 0

    def __call__(self, positions: ArrayLike) -> FloatArray:
        points = np.atleast_1d(np.asarray(positions, dtype=float))
        probes = self.basis.probes(points[None, :])
        return np.asarray(probes @ self.dofs.T).T


@dataclass(frozen=True)
class ConvergenceStudy:
    """Successive differences of a reference at n, 2n, 4n elements (time steps ``dts``).

    ``differences[0, k] = max|u_n - u_2n|`` and ``differences[1, k] = max|u_2n - u_4n|`` at
    ``times[k]``, the maximum taken over the DOF locations of the finest mesh.
    """

    n_elements: tuple[int, int, int]
    dts: tuple[float, float, float]
    times: FloatArray
    differences: FloatArray

    @property
    def orders(self) -> FloatArray:
        """Observed order ``log2(d_0/d_1)`` at each requested time."""
        return np.log2(self.differences[0] / self.differences[1])

    @property
    def order(self) -> float:
        """Observed order of the differences maximised over all requested times."""
        return float(np.log2(np.max(self.differences[0]) / np.max(self.differences[1])))

    @property
    def error_estimate(self) -> float:
        """Richardson estimate of the finest run's max error, ``d_1/(2**p - 1)``."""
        return float(np.max(self.differences[1]) / (2.0**self.order - 1.0))


def _step_schedule(times: ArrayLike, dt: float) -> tuple[FloatArray, list[tuple[int, float]]]:
    """Requested times and, per interval between them, ``(number of steps, step size <= dt)``.

    Steps are uniform inside each interval so that every requested time is hit exactly, and lie
    in (dt/2, dt] for intervals longer than dt; so a step grows by more than a factor 2 only
    after an interval shorter than dt/2.
    """
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size == 0 or t[0] < 0.0 or np.any(np.diff(t) <= 0.0):
        raise ValueError("times must be a non-empty, strictly increasing 1-D array, times[0] >= 0")
    spans = np.diff(np.concatenate([[0.0], t]))
    # The 1e-9 keeps a span that is a multiple of dt (up to rounding) from gaining a step.
    counts = np.ceil(spans / dt - 1e-9).astype(int)
    schedule = [
        (int(c), float(span / c) if c else 0.0) for c, span in zip(counts, spans, strict=True)
    ]
    return t, schedule


def two_layer_poiseuille_transient(
    *,
    a: float,
    L: float,
    rho1: float,
    mu1: float,
    rho2: float,
    mu2: float,
    F: float,
    times: ArrayLike,
    n_elements: int = 64,
    dt: float | None = None,
) -> FEProfiles:
    """Two-layer body-force Poiseuille start-up (SPEC §6.2), P2 in space, Crank–Nicolson in time.

    Solves ``rho(y) u_t = (mu(y) u_y)_y + rho(y) F`` on ``0 < y < L`` with ``u(0) = u(L) = 0``,
    ``u(y, 0) = 0``; fluid 1 (rho1, mu1) fills ``y < a``. The interface is a mesh node (uniform
    elements on each side, ``round(n_elements a/L)`` below it), so rho and mu are constant per
    element and the weak form imposes continuity of ``mu u_y`` at ``y = a`` exactly. Use
    ``n_elements a/L`` integer for nested meshes in convergence studies.

    The default ``dt`` is 0.2 % of the slowest-mode time scale ``L**2/(pi**2 max(mu/rho))``.
    The first step is replaced by four backward-Euler quarter steps (Rannacher start): the
    initial state violates ``u_t = F`` at the walls, and the high modes this excites would
    otherwise ring for the whole run, because Crank–Nicolson maps them to amplification ~ -1.
    """
    if not 0.0 < a < L:
        raise ValueError("need 0 < a < L")
    n_lower = min(max(round(n_elements * a / L), 1), n_elements - 1)
    nodes = np.concatenate(
        [np.linspace(0.0, a, n_lower + 1), np.linspace(a, L, n_elements - n_lower + 1)[1:]]
    )
    space = _LineP2(nodes)
    lower = space.points < a
    rho_q = np.where(lower, rho1, rho2)
    mu_q = np.where(lower, mu1, mu2)
    if dt is None:
        dt = 2e-3 * L**2 / (np.pi**2 * max(mu1 / rho1, mu2 / rho2))
    t, schedule = _step_schedule(times, dt)
    free = slice(1, space.size - 1)

    def theta_steps(u: FloatArray, theta: float, h: float, count: int) -> FloatArray:
        """``count`` theta-method steps of size h (theta = 1/2: CN, 1: backward Euler)."""
        lhs = space.banded(rho_q, theta * h * mu_q)[:, free]
        for _ in range(count):
            flux = -(1.0 - theta) * h * mu_q * space.gradient(u)
            rhs = space.integrate(rho_q * (space.values(u) + h * F), flux)
            u = np.zeros_like(u)
            u[free] = solve_banded(_BANDS, lhs, rhs[free])
        return u

    u = np.zeros(space.size)
    started = False
    states = []
    for count, h in schedule:
        if count and not started:
            u = theta_steps(u, 1.0, h / 4.0, 4)
            count -= 1
            started = True
        u = theta_steps(u, 0.5, h, count)
        states.append(u.copy())
    return space.profiles(t, states, iterations=0)


def mu_i_stress_tangent(
    gamma_dot: ArrayLike,
    p_e: ArrayLike,
    *,
    d_s: float,
    rho_star: float,
    mu1: float,
    mu2: float,
    I0: float,
    m: float,
    eta_min: float,
    eta_max: float,
) -> FloatArray:
    """``d tau/d gamma_dot`` of ``tau = eta_phys(gamma_dot, p_e) gamma_dot`` (SPEC §1.8, §6.6).

    Uncapped: ``mu1 p_e m exp(-m gamma_dot) + (mu2 - mu1) p_e I0 c/(I0 + c gamma_dot)**2`` with
    ``c = d_s sqrt(rho*/p_e)``; where the clip is active (or ``p_e <= 0``), ``tau`` is linear in
    gamma_dot and the tangent is the clipped viscosity itself. ``tau(gamma_dot)`` has a kink
    where ``eta_reg`` crosses ``eta_max``: the tangent drops there from ``eta_max`` to
    O(1) Pa s, which is what makes plain Newton fail (docs/physics.md §6.6).
    """
    gd, pe = np.broadcast_arrays(np.asarray(gamma_dot, dtype=float), np.asarray(p_e, dtype=float))
    eta = mu_i_viscosity(
        gd,
        pe,
        d_s=d_s,
        rho_star=rho_star,
        mu1=mu1,
        mu2=mu2,
        I0=I0,
        m=m,
        eta_min=eta_min,
        eta_max=eta_max,
    )
    pe_safe = np.where(pe > 0.0, pe, 1.0)
    c = d_s * np.sqrt(rho_star / pe_safe)
    papanastasiou = mu1 * pe_safe * m * np.exp(-m * gd)
    tangent = papanastasiou + (mu2 - mu1) * pe_safe * I0 * c / (I0 + c * gd) ** 2
    clipped = (eta >= eta_max) | (eta <= eta_min)
    return np.where(clipped, eta, tangent)


def _line_search(slope: Callable[[float], float], slope0: float, c2: float = 0.5) -> float:
    """Step ``s`` in (0, 1] along a descent direction of a convex energy, by its slope.

    Returns 1 if ``slope(1) <= c2 |slope0|``; otherwise brackets the root of the (increasing)
    slope in (0, 1) with Illinois regula falsi until ``|slope(s)| <= c2 |slope0|``.
    """
    lo, g_lo, hi = 0.0, slope0, 1.0
    g_hi = slope(hi)
    if g_hi <= c2 * abs(slope0):
        return 1.0
    kept = 0
    for _ in range(60):
        s = hi - g_hi * (hi - lo) / (g_hi - g_lo)
        g = slope(s)
        if abs(g) <= c2 * abs(slope0):
            return s
        # Illinois: halve the stale end's slope when the same end is kept twice in a row.
        if g > 0.0:
            hi, g_hi = s, g
            g_lo, kept = (0.5 * g_lo, kept) if kept == 1 else (g_lo, 1)
        else:
            lo, g_lo = s, g
            g_hi, kept = (0.5 * g_hi, kept) if kept == -1 else (g_hi, -1)
    return s


@dataclass(frozen=True)
class MuILayer:
    """A dry regularised mu(I) layer of depth ``H`` (m) down an incline of angle ``theta_rad``.

    Bulk density ``phi0 rho_g``, pressure ``rho g cos(theta) (H - z)``, viscosity
    :func:`cases.analytic.mu_i_viscosity` with grain diameter ``d_s``, ``rho* = rho_g`` (dry
    regime, docs/physics.md §1.8), friction coefficients ``mu1``, ``mu2``, ``I0``, the
    Papanastasiou exponent ``m`` and the clip ``[eta_min, eta_max]``.
    """

    H: float
    theta_rad: float
    phi0: float
    rho_g: float
    d_s: float
    mu1: float
    mu2: float
    I0: float
    m: float
    eta_min: float
    eta_max: float
    g: float = 9.81

    def rheology(self) -> dict[str, float]:
        """The keyword arguments of ``mu_i_viscosity`` and ``mu_i_stress_tangent``."""
        return {
            "d_s": self.d_s,
            "rho_star": self.rho_g,
            "mu1": self.mu1,
            "mu2": self.mu2,
            "I0": self.I0,
            "m": self.m,
            "eta_min": self.eta_min,
            "eta_max": self.eta_max,
        }


class _MuIStep:
    """One implicit step of a :class:`MuILayer` on a P2 space: its residual and Newton solve.

    Each step is the minimisation of a convex energy (``tau`` increases with gamma_dot), whose
    gradient is the residual. Newton uses the tangent :func:`mu_i_stress_tangent`; the line
    search works on the energy's slope along the Newton direction rather than on the residual
    norm, because at the cap kink the tangent jumps by three orders of magnitude and a
    residual-norm backtracking stalls (tens of tiny steps). Converged when the residual norm is
    below ``newton_rtol`` times that of the gravity load.
    """

    def __init__(self, layer: MuILayer, space: _LineP2, newton_rtol: float) -> None:
        rho = layer.phi0 * layer.rho_g
        self.space = space
        self.p_q = rho * layer.g * np.cos(layer.theta_rad) * (layer.H - space.points)
        self.rheology = layer.rheology()
        self.rho_q = np.full_like(self.p_q, rho)
        self.forcing = layer.g * np.sin(layer.theta_rad)
        self.free = slice(1, space.size)
        load = space.integrate(rho * self.forcing, 0.0)[self.free]
        self.tolerance = newton_rtol * np.linalg.norm(load)

    def residual(self, u: FloatArray, c0: float, history: FloatArray, h: float) -> FloatArray:
        """Free-DOF residual of ``rho (c0 u - history)/h - (tau(u_z))_z - rho g sin(theta)``."""
        u_z = self.space.gradient(u)
        tau = mu_i_viscosity(np.abs(u_z), self.p_q, **self.rheology) * u_z
        rate = self.space.values(c0 * u - history) / h
        return self.space.integrate(self.rho_q * (rate - self.forcing), tau)[self.free]

    def solve(self, u: FloatArray, c0: float, history: FloatArray, h: float) -> int:
        """Solve the step in place, starting from ``u``; return the number of iterations."""
        free = self.free
        r = self.residual(u, c0, history, h)
        for iteration in range(50):
            if np.linalg.norm(r) <= self.tolerance:
                return iteration
            kt = mu_i_stress_tangent(np.abs(self.space.gradient(u)), self.p_q, **self.rheology)
            jacobian = self.space.banded(self.rho_q * c0 / h, kt)[:, free]
            delta = solve_banded(_BANDS, jacobian, -r)

            def slope(s: float, delta: FloatArray = delta) -> float:
                trial = u.copy()
                trial[free] += s * delta
                return float(self.residual(trial, c0, history, h) @ delta)

            u[free] += _line_search(slope, float(r @ delta)) * delta
            r = self.residual(u, c0, history, h)
        raise RuntimeError(f"Newton did not converge: |R| = {np.linalg.norm(r):.3e}")


def mu_i_incline_transient(
    layer: MuILayer,
    *,
    times: ArrayLike,
    n_elements: int = 64,
    dt: float = 2.5e-4,
    grading: float = 2.0,
    newton_rtol: float = 1e-10,
) -> FEProfiles:
    """Start-up of a dry regularised mu(I) layer down an incline (docs/physics.md §6.6).

    Solves ``rho u_t = (eta(|u_z|, p) u_z)_z + rho g sin(theta)`` on ``0 < z < H`` with
    ``u(0) = 0``, ``u_z(H) = 0`` (natural, stress-free surface), ``u(z, 0) = 0``, for the
    density, pressure and rheology of ``layer`` (:class:`MuILayer`).

    Space: P2 on nodes ``z_i = H (1 - (1 - i/n)**grading)``. Near the surface
    ``u ~ (H - z)**1.5``; for P2 (local error ``h**3 |u'''|``) equidistribution needs
    ``grading >= 3/1.5 = 2``, which restores order 3 where a uniform mesh gives 1.5 (SPEC §6.6).
    Time: variable-step BDF2, first step backward Euler. SPEC §6.6 asks for ``dt <= 5e-4`` s to
    resolve the initial layer of time scale ``rho H**2/eta_max``; larger steps are allowed
    (BDF2 is L-stable) when only the long-time state matters. Each step is solved by Newton
    with a line search on the step's convex energy (:class:`_MuIStep`).
    """
    nodes = layer.H * (1.0 - (1.0 - np.linspace(0.0, 1.0, n_elements + 1)) ** grading)
    space = _LineP2(nodes)
    step = _MuIStep(layer, space, newton_rtol)
    t, schedule = _step_schedule(times, dt)
    sizes = [h for count, h in schedule if count]
    # Variable-step BDF2 is zero-stable for step ratios below 1 + sqrt(2).
    if any(later > 2.0 * earlier * (1.0 + 1e-9) for earlier, later in pairwise(sizes)):
        raise ValueError("requested times closer than dt/2 make the step grow by more than 2x")
    u = np.zeros(space.size)
    u_old, h_old = u, 0.0
    max_iterations = 0
    states = []
    for count, h in schedule:
        for _ in range(count):
            if h_old == 0.0:
                c0, history, guess = 1.0, u, u.copy()
            else:
                w = h / h_old
                c0 = (1.0 + 2.0 * w) / (1.0 + w)
                history = (1.0 + w) * u - w**2 / (1.0 + w) * u_old
                guess = u + w * (u - u_old)
            max_iterations = max(max_iterations, step.solve(guess, c0, history, h))
            u_old, u, h_old = u, guess, h
        states.append(u.copy())
    return space.profiles(t, states, iterations=max_iterations)


def observed_order(
    solver: Callable[..., FEProfiles],
    *,
    times: ArrayLike,
    n_elements: int,
    dt: float,
    refine_dt: bool = True,
    **parameters: Any,
) -> ConvergenceStudy:
    """Run ``solver`` at n, 2n, 4n elements and return the observed order of the differences.

    With ``refine_dt`` the step is halved with h, so the order is that of the full space-time
    error (asymptotically the smaller of the two orders, 2 for CN and BDF2); without it the
    common time-discretisation error cancels in the differences and the spatial order of the
    fully discrete scheme remains (3 for P2 on smooth or suitably graded problems).
    ``parameters`` are the other keyword arguments of ``solver``: the physical ones, or the
    ``layer`` of the mu(I) reference.
    """
    levels = (n_elements, 2 * n_elements, 4 * n_elements)
    dts = (dt, dt / 2.0, dt / 4.0) if refine_dt else (dt, dt, dt)
    runs = [
        solver(times=times, n_elements=n, dt=h, **parameters)
        for n, h in zip(levels, dts, strict=True)
    ]
    samples = runs[-1].basis.doflocs[0]
    values = [run(samples) for run in runs]
    differences = np.array(
        [
            np.max(np.abs(values[0] - values[1]), axis=1),
            np.max(np.abs(values[1] - values[2]), axis=1),
        ]
    )
    return ConvergenceStudy(
        n_elements=levels, dts=dts, times=runs[-1].times, differences=differences
    )
