"""The couette report section: the channel-flow profiles section shared with poiseuille."""

from reports.figures.channel_flows import section

__all__ = ["section"]
