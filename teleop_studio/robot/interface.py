"""The one interface a robot offers the control stack, so a real Baxter bridge can replace the simulation."""

from __future__ import annotations

from abc import ABC, abstractmethod

from teleop_studio.types import ArmCommand, RobotState


class Robot(ABC):
    """A dual-arm robot that takes validated arm commands and reports its state."""

    @abstractmethod
    def command(self, cmd: ArmCommand) -> None:
        """Apply a command; raise ``InvalidCommandError`` (changing nothing) if it is bad."""

    @abstractmethod
    def state(self) -> RobotState:
        """The latest measured state."""
