"""Writing NMEA 0183 (:mod:`~ingest.text.write.nmea`) and RTKLIB ``.pos``
(:mod:`~ingest.text.write.rtklib`) files from a FlightLog's GNSS stream."""
