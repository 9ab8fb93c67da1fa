"""How messages are stored: MCAP files of the exact wire frames (recordings/README.md).

- :mod:`.format`: the format's constants and the frames <-> MCAP message data mapping;
- :mod:`.writer`: `RecordingWriter`, one MCAP file with channels, schemas, stats and drops;
- :mod:`.reader`: `Recording`, reads a file, indexed or (truncated) by scanning; `repair`;
- :mod:`.recorder`: `Recorder`, the capture-socket loop with flushing and splitting;
- :mod:`.select`: `TopicFilter`, which topics a recorder or player takes.

Here, beside the runtime, because the `record` and `replay` nodes use it; users import it
from :mod:`liquidlab.tools.recording`.
"""
