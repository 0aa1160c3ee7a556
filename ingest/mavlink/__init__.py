"""MAVLink telemetry logs (``.tlog``): the reader :mod:`~ingest.mavlink.tlog` and its frame
scanner, inventory and field tables; the writer is in :mod:`ingest.mavlink.write`."""
