"""Recordings: MCAP files of the exact wire frames (recordings/README.md describes the format).

- :mod:`.format`: the format's constants and the frames <-> MCAP message data mapping;
- :mod:`.writer`: `RecordingWriter`, one MCAP file with channels, schemas, stats and drops;
- :mod:`.reader`: `Recording`, reads a file, indexed or (truncated) by scanning; `repair`;
- :mod:`.recorder`: `Recorder`, the capture-socket loop with flushing and splitting;
- :mod:`.player`: `Player`, publishes a recording into a graph with its timing.
"""

from .format import pack_frames, unpack_frames
from .reader import Recorded, Recording, RecordingError, repair
from .writer import RecordingWriter

__all__ = ["Recorded", "Recording", "RecordingError", "RecordingWriter", "pack_frames", "repair", "unpack_frames"]
