"""One exception hierarchy for swqp.

Every error raised on purpose by swqp derives from :class:`SwqpError`, so that a
caller can catch all of them at once. Messages say what was wrong and what to do.
"""

from __future__ import annotations


class SwqpError(Exception):
    """Base class of every error raised by swqp."""


class InvalidInputError(SwqpError, ValueError):
    """An argument has the wrong shape, a non-finite value, or is out of range."""


class InvalidObstacleError(InvalidInputError):
    """An obstacle was built with invalid parameters (e.g. a negative radius)."""


class RobotModelError(SwqpError):
    """A robot model could not be loaded or is inconsistent."""


class PathError(SwqpError):
    """A file or folder given by the caller cannot be used as asked: a directory
    where a file is expected, a missing folder, no permission, or not text."""


class ScenarioError(SwqpError):
    """A scenario name is unknown or a scenario file is malformed."""


class SceneError(SwqpError):
    """A planning-scene file (MoveIt YAML / JSON, MJCF) cannot be read or is malformed;
    the message names the file, the object and the field."""


class SolverError(SwqpError):
    """A QP solver name is unknown or the solver is not installed."""


class ViewerError(SwqpError):
    """The requested viewer cannot be opened (e.g. no display)."""


class CampaignError(SwqpError):
    """A campaign cannot run as asked (bad names, a mismatched output file, no Ray)."""
