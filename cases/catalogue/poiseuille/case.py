"""poiseuille: body-force start-up between no-slip walls, one layer against the exact
series, two layers against a scikit-fem P2 / Crank-Nicolson reference (SPEC §6.2)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from cases.analytic import poiseuille_startup, two_layer_poiseuille_steady
from cases.catalogue.channel_flows import ChannelFlow
from cases.fem1d import observed_order, two_layer_poiseuille_transient


class Poiseuille(ChannelFlow):
    name = "poiseuille"
    title = "Body-force Poiseuille start-up, one or two layers (SPEC §6.2)"
    variants = {"two-layer": {"rho_upper": 2000.0, "eta_upper": 2.5}}
    validation_matrix = ({}, {"rho_upper": 2000.0, "eta_upper": 2.5})

    def _two_layer(self, params: Mapping[str, Any]) -> bool:
        return (params["rho_upper"], params["eta_upper"]) != (
            params["rho_lower"],
            params["eta_lower"],
        )

    def velocity_scale(self, params: Mapping[str, Any]) -> float:
        y = np.linspace(0.0, params["L"], 401)
        return float(np.max(self._steady(params, y)))

    def _steady(self, params: Mapping[str, Any], y: np.ndarray) -> np.ndarray:
        return two_layer_poiseuille_steady(
            y,
            a=params["interface"],
            L=params["L"],
            rho1=params["rho_lower"],
            mu1=params["eta_lower"],
            rho2=params["rho_upper"],
            mu2=params["eta_upper"],
            F=params["body_force"],
        )

    def reference(
        self, params: Mapping[str, Any], times: np.ndarray
    ) -> tuple[Callable[[np.ndarray, int], np.ndarray], dict[str, Any]]:
        L, F = params["L"], params["body_force"]
        if not self._two_layer(params):
            nu = params["eta_lower"] / params["rho_lower"]
            return (
                lambda y, k: poiseuille_startup(y, times[k], L=L, nu=nu, F=F),
                {"kind": "exact series (SPEC §6.2)"},
            )
        kw = {
            "a": params["interface"],
            "L": L,
            "rho1": params["rho_lower"],
            "mu1": params["eta_lower"],
            "rho2": params["rho_upper"],
            "mu2": params["eta_upper"],
            "F": F,
        }
        fe = two_layer_poiseuille_transient(times=times, n_elements=64, **kw)
        study = observed_order(
            two_layer_poiseuille_transient, times=times[-1:], n_elements=16, dt=1e-3, **kw
        )
        return (
            lambda y, k: fe(np.clip(y, 0.0, L))[k],
            {
                "kind": "scikit-fem P2 / Crank-Nicolson, 64 elements (SPEC §6.2)",
                "fe_observed_order": study.order,
                "fe_error_estimate_m_s": study.error_estimate,
            },
        )
