"""Writing MAVLink 2 tlogs: :mod:`~ingest.mavlink.write.tlog` and the recorder clock it
stamps records with (:mod:`~ingest.mavlink.write.clocks`)."""
