"""Exact solutions of the continuum equations used by the verification problems (SPEC §6).

Every function is vectorised with numpy broadcasting over its array arguments (positions and,
where the solution is transient, times). Units are SI throughout. The regularised mu(I)
viscosity of docs/physics.md §1.8 is offered here (computed by the solver's own kernel) for the 1-D
finite-element solver (:mod:`cases.fem1d`) and the tests share.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq
from scipy.special import lambertw

from solver.rheology import regularised_viscosity_array

FloatArray = NDArray[np.float64]

# Number of series modes evaluated at once; bounds the temporary (points x modes) array.
_MODE_CHUNK = 512


def _modes_needed(s: FloatArray, eps: float | FloatArray) -> FloatArray:
    """Smallest real N with ``exp(-N**2 s) / N**2 <= eps`` (both series tails reduce to this).

    With ``x = N**2`` the condition is ``x s exp(x s) >= s/eps``, i.e. ``x = W(s/eps)/s`` with
    the Lambert W function; at ``s = 0`` it degenerates to ``x = 1/eps``.
    """
    positive = s > 0.0
    s_safe = np.where(positive, s, 1.0)
    x = np.where(positive, lambertw(s_safe / eps).real / s_safe, 1.0 / eps)
    return np.sqrt(x)


def _decaying_sine_series(
    eta: FloatArray, s: FloatArray, n: FloatArray, coeff: FloatArray, n_max: FloatArray
) -> FloatArray:
    """``sum_n coeff_n sin(n pi eta) exp(-n**2 s)`` per point, keeping only modes ``n <= n_max``.

    ``eta``, ``s`` and ``n_max`` are 1-D arrays over points; ``n`` and ``coeff`` over modes.
    Modes are summed in chunks so that points needing few modes (late times) cost little.
    """
    total = np.zeros_like(eta)
    for start in range(0, n.size, _MODE_CHUNK):
        n_c = n[start : start + _MODE_CHUNK]
        active = np.flatnonzero(n_max >= n_c[0])
        if active.size == 0:
            break
        keep = n_c[None, :] <= n_max[active, None]
        terms = (
            coeff[start : start + _MODE_CHUNK][None, :]
            * np.sin(np.pi * eta[active, None] * n_c[None, :])
            * np.exp(-(n_c[None, :] ** 2) * s[active, None])
        )
        total[active] += np.sum(np.where(keep, terms, 0.0), axis=1)
    return total


def poiseuille_startup(
    y: ArrayLike,
    t: ArrayLike,
    *,
    L: float,
    nu: float,
    F: float,
    n_terms: int | None = None,
    rtol: float = 1e-10,
) -> FloatArray:
    """Body-force Poiseuille start-up between no-slip walls ``y = 0, L`` (docs/physics.md §6.2).

    ``u = F y (L - y)/(2 nu) - sum_{n odd} 4 F L**2/(nu n**3 pi**3) sin(n pi y/L)
    exp(-n**2 pi**2 nu t/L**2)``, starting from rest at ``t = 0``.

    Truncation bound (used when ``n_terms`` is None): keeping the odd modes ``n <= N``, the tail
    is bounded by ``4 F L**2/(nu pi**3) exp(-(N+2)**2 s) sum_{n odd >= N+2} n**-3`` with
    ``s = pi**2 nu t/L**2``, and ``sum_{n odd >= N+2} n**-3 <= (1/2) int_N^inf x**-3 dx =
    1/(4 N**2)``. Relative to the centre-line velocity ``F L**2/(8 nu)`` the tail is therefore
    at most ``(8/pi**3) exp(-(N+2)**2 s)/N**2 <= (8/pi**3) exp(-N**2 s)/N**2``; N is chosen per
    point so that the last form is ``<= rtol``. At ``t = 0`` the terms decay only like ``1/n**3``
    and ``N ~ (8/(pi**3 rtol))**0.5`` (about 5e4 for ``rtol = 1e-10``); at ``t >= 0.01 L**2/nu``
    a dozen modes suffice.

    ``n_terms``, if given, fixes the number of odd modes ``n = 1, 3, ..., 2 n_terms - 1``.
    """
    y_b, t_b = np.broadcast_arrays(np.asarray(y, dtype=float), np.asarray(t, dtype=float))
    eta = y_b.ravel() / L
    s = np.pi**2 * nu * t_b.ravel() / L**2
    if n_terms is None:
        # +2: the largest odd mode kept must be >= N for the bound to hold.
        n_max = _modes_needed(s, rtol * np.pi**3 / 8.0) + 2.0
        n_terms = int(np.ceil((np.max(n_max, initial=1.0) + 1.0) / 2.0))
    else:
        n_max = np.full_like(s, np.inf)
    n = 2.0 * np.arange(n_terms) + 1.0
    coeff = 4.0 * F * L**2 / (nu * np.pi**3 * n**3)
    steady = F * y_b.ravel() * (L - y_b.ravel()) / (2.0 * nu)
    u = steady - _decaying_sine_series(eta, s, n, coeff, n_max)
    return u.reshape(y_b.shape)


def couette_startup(
    y: ArrayLike,
    t: ArrayLike,
    *,
    L: float,
    nu: float,
    U: float,
    n_terms: int | None = None,
    rtol: float = 1e-12,
) -> FloatArray:
    """Couette start-up: wall ``y = L`` moves at U from ``t = 0``, ``y = 0`` is fixed (SPEC §6.3).

    ``u = U y/L + sum_{n >= 1} 2 U (-1)**n/(n pi) sin(n pi y/L) exp(-n**2 pi**2 nu t/L**2)``.

    Truncation bound (used when ``n_terms`` is None): for modes ``n > N``,
    ``n**2 >= N**2 + 2 N (n - N)`` and ``1/n <= 1/N``, so the tail is at most
    ``(2 U/pi) exp(-N**2 s)/N * sum_{j >= 1} exp(-2 N s j) <= (U/(pi s)) exp(-N**2 s)/N**2``
    with ``s = pi**2 nu t/L**2``; N is chosen per point so that this is ``<= rtol U``.
    At ``t = 0`` the series is the Fourier series of a jump (terms ~ 1/n, Gibbs overshoot near
    ``y = L``), so its pointwise limit, the initial condition ``u = U [y = L]``, is returned.

    ``n_terms``, if given, fixes the modes ``n = 1, ..., n_terms`` (and is used at ``t = 0`` too).
    """
    y_b, t_b = np.broadcast_arrays(np.asarray(y, dtype=float), np.asarray(t, dtype=float))
    eta = y_b.ravel() / L
    s = np.pi**2 * nu * t_b.ravel() / L**2
    if n_terms is None:
        started = s > 0.0
        # +1: the largest mode kept must be >= N for the bound to hold.
        n_max = np.zeros_like(s)
        n_max[started] = _modes_needed(s[started], np.pi * rtol * s[started]) + 1.0
        n_terms = int(np.ceil(np.max(n_max, initial=1.0)))
    else:
        started = np.ones_like(s, dtype=bool)
        n_max = np.full_like(s, np.inf)
    n = np.arange(1.0, n_terms + 1.0)
    coeff = 2.0 * U * (-1.0) ** n / (n * np.pi)
    u = np.where(
        started,
        U * eta + _decaying_sine_series(eta, s, n, coeff, n_max),
        np.where(eta >= 1.0, U, 0.0),
    )
    return u.reshape(y_b.shape)


def two_layer_poiseuille_steady(
    y: ArrayLike,
    *,
    a: float,
    L: float,
    rho1: float,
    mu1: float,
    rho2: float,
    mu2: float,
    F: float,
) -> FloatArray:
    """Steady two-layer body-force Poiseuille flow, fluid 1 in ``0 < y < a`` (docs/physics.md §6.2).

    ``u1 = -rho1 F y**2/(2 mu1) + A1 y`` and ``u2 = -rho2 F (y - L)**2/(2 mu2) + A2 (y - L)``
    satisfy the no-slip walls; A1, A2 follow from continuity of ``u`` and of the shear stress
    ``mu u_y`` at ``y = a`` (a 2x2 linear system).
    """
    y_arr = np.asarray(y, dtype=float)
    b = a - L
    matrix = np.array([[a, -b], [mu1, -mu2]])
    rhs = np.array(
        [rho1 * F * a**2 / (2.0 * mu1) - rho2 * F * b**2 / (2.0 * mu2), rho1 * F * a - rho2 * F * b]
    )
    A1, A2 = np.linalg.solve(matrix, rhs)
    u1 = -rho1 * F * y_arr**2 / (2.0 * mu1) + A1 * y_arr
    u2 = -rho2 * F * (y_arr - L) ** 2 / (2.0 * mu2) + A2 * (y_arr - L)
    return np.where(y_arr <= a, u1, u2)


def taylor_green(
    x: ArrayLike, y: ArrayLike, t: ArrayLike, *, L: float, U: float, nu: float, rho: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Taylor–Green vortex on the periodic square of side L (SPEC §6.4); returns ``(u, v, p)``.

    ``u = U e^{bt} cos(2 pi x/L) sin(2 pi y/L)``, ``v = -U e^{bt} sin(2 pi x/L) cos(2 pi y/L)``,
    ``p = -(rho U**2/4) e^{2bt} [cos(4 pi x/L) + cos(4 pi y/L)]``, ``b = -8 pi**2 nu/L**2``.
    """
    k = 2.0 * np.pi / L
    x_a, y_a, t_a = (np.asarray(arg, dtype=float) for arg in (x, y, t))
    decay = np.exp(-2.0 * nu * k**2 * t_a)
    u = U * decay * np.cos(k * x_a) * np.sin(k * y_a)
    v = -U * decay * np.sin(k * x_a) * np.cos(k * y_a)
    p = -0.25 * rho * U**2 * decay**2 * (np.cos(2.0 * k * x_a) + np.cos(2.0 * k * y_a))
    return u, v, p


def taylor_green_kinetic_energy_ratio(t: ArrayLike, *, L: float, nu: float) -> FloatArray:
    """Kinetic energy of the Taylor–Green vortex relative to ``t = 0``: ``e^{2bt}`` (SPEC §6.4)."""
    return np.exp(-16.0 * np.pi**2 * nu * np.asarray(t, dtype=float) / L**2)


def bagnold_inertial_number(*, theta_rad: float, mu1: float, mu2: float, I0: float) -> float:
    """Uniform inertial number of steady mu(I) flow down an incline (docs/physics.md §6.5).

    ``mu(I) = tan(theta)`` everywhere gives ``I_theta = I0 (tan theta - mu1)/(mu2 - tan theta)``;
    a steady flowing layer exists only for ``atan(mu1) < theta < atan(mu2)``.
    """
    tan_theta = np.tan(theta_rad)
    if not mu1 < tan_theta < mu2:
        raise ValueError(f"no steady Bagnold flow: need mu1 < tan(theta)={tan_theta:.4g} < mu2")
    return float(I0 * (tan_theta - mu1) / (mu2 - tan_theta))


def bagnold_profile(
    z: ArrayLike,
    *,
    H: float,
    theta_rad: float,
    phi0: float,
    d_s: float,
    mu1: float,
    mu2: float,
    I0: float,
    g: float = 9.81,
) -> FloatArray:
    """Steady Bagnold velocity of a dry mu(I) layer of thickness H, ``z`` from the base (SPEC §6.5).

    ``gamma_dot = (I_theta/d_s) sqrt(phi0 g cos(theta) (H - z))`` integrates, with no slip at the
    base, to ``u = (2/3)(I_theta/d_s) sqrt(phi0 g cos theta) [H**1.5 - (H - z)**1.5]``.
    The grain density drops out: only ``rho/rho* = phi0`` enters (dry regime, ``rho* = rho_g``).
    """
    inertial = bagnold_inertial_number(theta_rad=theta_rad, mu1=mu1, mu2=mu2, I0=I0)
    depth = H - np.asarray(z, dtype=float)
    scale = (2.0 / 3.0) * inertial / d_s * np.sqrt(phi0 * g * np.cos(theta_rad))
    return scale * (H**1.5 - depth**1.5)


def creep_shear_rate(
    p_e: ArrayLike, *, theta_rad: float, mu1: float, m: float, eta_max: float
) -> FloatArray:
    """Steady shear rate of a sub-critical (``tan theta < mu1``) regularised layer (SPEC §6.5).

    The shear stress is ``tan(theta) p_e``. Where the cap is active, ``eta_max gamma_dot`` carries
    it; elsewhere the Papanastasiou term ``mu1 p_e (1 - exp(-m gamma_dot))`` does, giving the
    depth-independent ``-ln(1 - tan theta/mu1)/m``. Since the clipped stress is the minimum of the
    two increasing branches, the shear rate is the maximum of the two inverses:
    ``gamma_dot = max(tan(theta) p_e/eta_max, -ln(1 - tan(theta)/mu1)/m)``. The (mu2 - mu1) term of
    SPEC §1.8 is neglected; it adds a viscosity ``(mu2 - mu1) d_s sqrt(rho* p_e)/I0`` of order
    0.1 Pa s, negligible against ``eta_max``.
    """
    tan_theta = np.tan(theta_rad)
    if not 0.0 <= tan_theta < mu1:
        raise ValueError(f"creep needs 0 <= tan(theta)={tan_theta:.4g} < mu1={mu1:.4g}")
    capped = tan_theta * np.asarray(p_e, dtype=float) / eta_max
    return np.maximum(capped, -np.log1p(-tan_theta / mu1) / m)


def standing_wave_frequency(k: ArrayLike, d: float, g: float = 9.81) -> FloatArray:
    """Angular frequency of a linear standing wave of wavenumber k in depth d (SPEC §6.9).

    ``omega**2 = g k tanh(k d)``; a closed tank of length L_t has ``k = n pi/L_t`` for mode n.
    """
    k_arr = np.asarray(k, dtype=float)
    return np.sqrt(g * k_arr * np.tanh(k_arr * d))


def standing_wave_frequency_compressible(k: float, d: float, c0: float, g: float = 9.81) -> float:
    """Linear standing-wave frequency of the weakly compressible model (linear EOS, gamma = 1).

    With ``p = c0^2 (rho - rho0)`` the rest state is ``rho_b = rho0 exp(g (d - y)/c0^2)`` and
    the flow from rest stays irrotational (barotropic fluid), ``u = grad phi``, with
    ``phi_tt = c0^2 lap(phi) - g phi_y``, ``phi_y = 0`` on the bed and ``phi_tt = -g phi_y`` at
    the surface. ``phi = cos(kx) e^{-i omega t} e^{beta y} (cosh q y - (beta/q) sinh q y)``
    with ``beta = g/(2 c0^2)`` and ``q^2 = beta^2 + k^2 - omega^2/c0^2`` then requires
    ``omega^2 (1 - (beta/q) tanh qd) = g (q^2 - beta^2)/q tanh qd``, solved here for omega.
    It tends to ``g k tanh(kd)`` as c0 grows; for the catalogue tank (k = pi, d = 0.5 m,
    c0 = 22 m/s) it is 4.0e-4 lower.
    """
    beta = g / (2.0 * c0 * c0)

    def residual(omega: float) -> float:
        q = np.sqrt(beta * beta + k * k - omega * omega / (c0 * c0))
        t = np.tanh(q * d)
        return omega * omega * (1.0 - beta / q * t) - g * (q * q - beta * beta) / q * t

    w0 = float(standing_wave_frequency(k, d, g))
    return float(brentq(residual, 0.5 * w0, min(1.5 * w0, 0.999 * c0 * k)))


def standing_wave_viscous_decay_rate(k: ArrayLike, nu: float) -> FloatArray:
    """Amplitude decay rate ``2 nu k**2`` of a standing wave by bulk viscosity (SPEC §6.9).

    This is the free-slip (irrotational-bulk) rate; no-slip walls add boundary-layer damping.
    """
    return 2.0 * nu * np.asarray(k, dtype=float) ** 2


def mu_i_viscosity(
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
    """Regularised, capped mu(I) viscosity ``eta_phys(gamma_dot, p_e)`` (SPEC §1.8 with E5).

    ``eta_reg = mu1 p_e (1 - exp(-m gamma_dot))/gamma_dot
    + (mu2 - mu1) d_s sqrt(rho* p_e)/(I0 + I)``, ``I = gamma_dot d_s sqrt(rho*/p_e)``,
    ``eta_phys = clip(eta_reg, eta_min, eta_max)``, and ``eta_min`` where ``p_e <= 0``.
    ``gamma_dot = sqrt(2 E:E) >= 0`` (E5), so that in simple shear ``eta gamma_dot = mu(I) p_e``
    for ``m -> inf``. The Papanastasiou factor is ``-expm1(-m gamma_dot)/gamma_dot``, replaced by
    its limit m when ``m gamma_dot < 1e-8`` (where the relative error of the limit is < 1e-8).
    """
    gd, pe = np.broadcast_arrays(np.asarray(gamma_dot, dtype=float), np.asarray(p_e, dtype=float))
    # one implementation: the solver's own kernel, so the references use the model's rheology
    eta = regularised_viscosity_array(
        np.ascontiguousarray(gd, dtype=float),
        np.ascontiguousarray(pe, dtype=float),
        d_s,
        rho_star,
        mu1,
        mu2,
        I0,
        m,
        eta_min,
        eta_max,
    )
    return eta.reshape(gd.shape)


@dataclass(frozen=True)
class TwoLayerModes:
    """Normal modes of a lower layer (density ``rho_lower``, depth ``h_lower``, rigid bottom)
    under an upper layer (``rho_upper``, ``h_upper``) with a free surface: linear, inviscid and
    incompressible, horizontal wavenumber ``k``.

    With time factor exp(lambda t) and Lambda = lambda^2 the dispersion relation (Lamb 1932,
    §231) is ``Lambda^2 (rho_l coth(k h_l) coth(k h_u) + rho_u) + Lambda rho_l g k (coth(k h_l)
    + coth(k h_u)) + (rho_l - rho_u) g^2 k^2 = 0``. Heavy over light (rho_u > rho_l) gives one
    positive root (the Rayleigh-Taylor growth rate sqrt(Lambda)) and one negative root (a
    surface-gravity wave of frequency sqrt(-Lambda)): a seeded interface starts both.
    """

    k: float
    g: float
    rho_lower: float
    h_lower: float
    rho_upper: float
    h_upper: float

    @property
    def roots(self) -> tuple[float, float]:
        """Lambda of the two modes, largest first."""
        cl, cu = 1.0 / np.tanh(self.k * self.h_lower), 1.0 / np.tanh(self.k * self.h_upper)
        gk = self.g * self.k
        a = self.rho_lower * cl * cu + self.rho_upper
        b = self.rho_lower * gk * (cl + cu)
        c = (self.rho_lower - self.rho_upper) * gk * gk
        disc = np.sqrt(b * b - 4.0 * a * c)
        return float((-b + disc) / (2.0 * a)), float((-b - disc) / (2.0 * a))

    @property
    def growth_rate(self) -> float:
        """Rayleigh-Taylor growth rate [1/s]; 0 for a stable stratification."""
        return float(np.sqrt(max(self.roots[0], 0.0)))

    def _upper_ratio(self, lam: float) -> float:
        # upper potential b cosh(k z) + c sinh(k z) (z above the interface): b = -c R
        su, cu = np.sinh(self.k * self.h_upper), np.cosh(self.k * self.h_upper)
        gk = self.g * self.k
        return float((lam * su + gk * cu) / (lam * cu + gk * su))

    def shape(self, lam: float, y: ArrayLike) -> FloatArray:
        """Vertical displacement of mode ``lam`` at height ``y`` for a unit interface
        displacement: sinh(k y)/sinh(k h_l) below, cosh(k z) - R sinh(k z) above."""
        y = np.asarray(y, dtype=float)
        z = y - self.h_lower
        below = np.sinh(self.k * y) / np.sinh(self.k * self.h_lower)
        above = np.cosh(self.k * z) - self._upper_ratio(lam) * np.sinh(self.k * z)
        return np.where(z < 0.0, below, above)

    def seeded_amplitudes(self, a0: float) -> tuple[float, float]:
        """Interface amplitudes of the two modes when the interface starts displaced by ``a0``
        and the surface flat, from rest (the surface displacements cancel at t = 0)."""
        r = [float(self.shape(lam, self.h_lower + self.h_upper)) for lam in self.roots]
        return a0 * r[1] / (r[1] - r[0]), -a0 * r[0] / (r[1] - r[0])

    @staticmethod
    def time_factor(lam: float, t: ArrayLike) -> FloatArray:
        """cosh(sqrt(lam) t) for a growing mode, cos(sqrt(-lam) t) for a wave."""
        t = np.asarray(t, dtype=float)
        return np.cosh(np.sqrt(lam) * t) if lam > 0.0 else np.cos(np.sqrt(-lam) * t)
