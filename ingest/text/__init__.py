"""Text GNSS references: NMEA 0183 logs (:mod:`~ingest.text.nmea`) and RTKLIB ``.pos``
solutions (:mod:`~ingest.text.rtklib`); the writers are in :mod:`ingest.text.write`."""
