"""One base class for every error this package raises, so callers can catch ours and nobody else's."""

from __future__ import annotations


class TeleopError(Exception):
    """Base of all Teleop Studio errors. Messages state the cause and the remedy."""


class RobotDescriptionError(TeleopError):
    """The robot's URDF, meshes or SRDF cannot be found or parsed."""


class InvalidCommandError(TeleopError, ValueError):
    """A command to the robot is non-finite, mis-shaped or outside the joint limits; nothing was changed."""


class RendererError(TeleopError):
    """A sensor renderer could not start or produce a frame."""


class SceneError(TeleopError, KeyError):
    """An unknown scene or scene object was asked for."""
