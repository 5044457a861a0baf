"""The catalogue: case name -> case instance."""

from __future__ import annotations

from pathlib import Path

from cases.case import Case, CaseError
from cases.catalogue.channel_flows import Couette, Poiseuille
from cases.catalogue.granular_slides import GrilliSubmerged, TajnesaeiDry, VirouletSubaerial
from cases.catalogue.heinrich_wedge import HeinrichWedge
from cases.catalogue.slope_basin import SlopeBasin
from cases.catalogue.standing_wave import StandingWave
from cases.catalogue.stratified_column import StratifiedColumn
from cases.catalogue.taylor_green import TaylorGreen
from cases.declarative import discover

CATALOGUE: dict[str, Case] = {
    c.name: c
    for c in (
        StratifiedColumn(),
        Poiseuille(),
        Couette(),
        TaylorGreen(),
        StandingWave(),
        SlopeBasin(),
        TajnesaeiDry(),
        GrilliSubmerged(),
        VirouletSubaerial(),
        HeinrichWedge(),
        *discover(Path(__file__).parent / "catalogue"),
    )
}


def get_case(name: str) -> Case:
    """The catalogue case called ``name`` (error lists the known ones)."""
    try:
        return CATALOGUE[name]
    except KeyError:
        raise CaseError(
            f"unknown case {name!r}; known cases: {', '.join(sorted(CATALOGUE))}"
        ) from None
