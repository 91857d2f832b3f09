"""Recording: sessions to MCAP (Foxglove schemas) and back, plus the live studio's background recorder."""

from teleop_studio.data.reading import (
    DemoReader,
    GateRecord,
    RawMessage,
    RecordingSummary,
    TimedCommand,
    TimedImage,
    TimedState,
    TrialEvent,
)
from teleop_studio.data.recorder import Recorder, RecorderConfig, RecorderStats
from teleop_studio.data.recording import DemoWriter, RecordingError, RecordingMetadata, WriterConfig

__all__ = [
    "DemoReader",
    "DemoWriter",
    "GateRecord",
    "RawMessage",
    "Recorder",
    "RecorderConfig",
    "RecorderStats",
    "RecordingError",
    "RecordingMetadata",
    "RecordingSummary",
    "TimedCommand",
    "TimedImage",
    "TimedState",
    "TrialEvent",
    "WriterConfig",
]
