"""PX4 ULog files (``.ulg``), read only: the reader :mod:`~ingest.px4.ulog` and its field
tables (:mod:`~ingest.px4.streams`)."""
