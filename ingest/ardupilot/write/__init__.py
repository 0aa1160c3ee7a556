"""Writing DataFlash logs: :mod:`~ingest.ardupilot.write.dataflash` (the log) and
:mod:`~ingest.ardupilot.write.records` (the message set it writes, record encoding)."""
