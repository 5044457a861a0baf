"""couette: the upper wall moves at U from t = 0, against the exact series (SPEC §6.3)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from cases.analytic import couette_startup
from cases.catalogue.channel_flows import ChannelFlow


class Couette(ChannelFlow):
    name = "couette"
    title = "Couette start-up with a moving no-slip wall (SPEC §6.3)"

    def default_parameters(self) -> dict[str, Any]:
        return {**super().default_parameters(), "body_force": 0.0, "wall_speed": 0.1}

    def velocity_scale(self, params: Mapping[str, Any]) -> float:
        return abs(params["wall_speed"])

    def reference(
        self, params: Mapping[str, Any], times: np.ndarray
    ) -> tuple[Callable[[np.ndarray, int], np.ndarray], dict[str, Any]]:
        nu, L, U = params["eta_lower"] / params["rho_lower"], params["L"], params["wall_speed"]
        return (
            lambda y, k: couette_startup(y, times[k], L=L, nu=nu, U=U),
            {"kind": "exact series (SPEC §6.3)"},
        )
