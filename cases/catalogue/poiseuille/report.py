"""The poiseuille report section: the channel-flow profiles section shared with couette."""

from reports.figures.channel_flows import section

__all__ = ["section"]
