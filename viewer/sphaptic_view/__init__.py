"""sphaptic-view: the live Rerun viewer and recording converter of sphaptic."""

__version__ = "0.1.0"
