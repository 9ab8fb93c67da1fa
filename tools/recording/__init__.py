"""Recordings, the API users import: the format lives in :mod:`liquidlab.nodes.recording`, which
the `record` and `replay` nodes use; here are the player, the in-hub recorder and `info`'s summary.
"""

from liquidlab.nodes.recording.format import pack_frames, unpack_frames
from liquidlab.nodes.recording.reader import Recorded, Recording, RecordingError, repair
from liquidlab.nodes.recording.writer import RecordingWriter

__all__ = ["Recorded", "Recording", "RecordingError", "RecordingWriter", "pack_frames", "repair", "unpack_frames"]
