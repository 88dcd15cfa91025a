"""The project's error hierarchy.

Every error a user can cause (a config, a parameters file, a message, a bag)
is one of these, with a message naming the field, the value, the rule and a fix.
"""

from __future__ import annotations


class FormationError(Exception):
    """Base class of every error this project raises on purpose."""


class ConfigError(FormationError, ValueError):
    """A configuration or parameter value breaks a rule (the message names field, value, rule, fix)."""


class GraphError(ConfigError):
    """A sensing graph or framework is malformed, or not (minimally, infinitesimally) rigid."""


class MeasurementError(FormationError, ValueError):
    """A measurement cannot be used (NaN, wrong frame, wrong size, stale)."""


class BagError(FormationError, ValueError):
    """A bag cannot be read, written or replayed (truncated, corrupt or foreign)."""
