"""smarod: the Cosserat-rod model of the smarod continuum robot, as a native module."""

from smarod._native import VERSION as __version__
from smarod._native import norm3

__all__ = ["__version__", "norm3"]
