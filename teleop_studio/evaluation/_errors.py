"""The evaluation's own error; data problems raise the data layer's ``DatasetError`` instead."""

from __future__ import annotations

from teleop_studio.errors import TeleopError


class EvaluationError(TeleopError, ValueError):
    """An evaluation was configured badly or could not finish; the message says what to change."""
