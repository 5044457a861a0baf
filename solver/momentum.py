"""Pair terms of the momentum equation (paper Eqs. 16-17; SPEC §1.6).

``du_i/dt = -(1/rho_i) sum_j (p_i + p_j) grad_i W_ij V_j
            + (1/rho_i) sum_j [4 eta_i eta_j / (eta_i + eta_j)] (r_ij . grad_i W_ij)
              / (r_ij^2 + eps h^2) (u_i - u_j) V_j + g`` (eps = 0.01 in the paper).
Both pair terms are antisymmetric once multiplied by ``m_i = rho_i V_i``, so momentum is
conserved between fluid particles. Each returns the contribution before division by rho_i.
"""

from __future__ import annotations

from numba import njit


@njit(inline="always", fastmath=True, cache=True)
def pressure_pair(p_i: float, p_j: float, fv: float, rx: float, ry: float) -> tuple[float, float]:
    """``-(p_i + p_j) grad_i W_ij V_j`` with ``fv = (W'/r) V_j`` (Hu-Adams form)."""
    c = -(p_i + p_j) * fv
    return c * rx, c * ry


@njit(inline="always", fastmath=True, cache=True)
def harmonic_viscosity(eta_i: float, eta_j: float) -> float:
    """``4 eta_i eta_j / (eta_i + eta_j)`` (= 2 eta for equal viscosities); 0 if both vanish."""
    s = eta_i + eta_j
    if s <= 0.0:
        return 0.0
    return 4.0 * eta_i * eta_j / s


@njit(inline="always", fastmath=True, cache=True)
def viscous_pair(
    eta_ij: float, fv: float, r2: float, eps2: float, du: float, dv: float
) -> tuple[float, float]:
    """Morris Laplacian pair term; ``r_ij . grad_i W_ij = (W'/r) r^2``, ``du = u_i - u_j``.

    ``eps2`` is the regularisation of the denominator (paper Eq. 17: ``0.01 h^2``; see
    ``Numerics.viscous_regularisation``).
    """
    c = eta_ij * fv * r2 / (r2 + eps2)
    return c * du, c * dv
