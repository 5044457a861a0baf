"""The viroulet-subaerial report section: the profile, snapshot and gauge section that the three
granular slides share."""

from reports.figures.granular_slides import section

__all__ = ["section"]
