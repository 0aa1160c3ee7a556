"""ArduPilot DataFlash logs (``.bin``): the reader :mod:`~ingest.ardupilot.dataflash` and its
record layout, scan, field tables and streams; the writer is in :mod:`ingest.ardupilot.write`."""
