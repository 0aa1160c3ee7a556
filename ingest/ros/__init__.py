"""ROS 1 bags, ROS 2 bags and MCAP files: one reader each (:mod:`~ingest.ros.bag1`,
:mod:`~ingest.ros.bag2`, :mod:`~ingest.ros.mcapfile`) describing its container, and the
pipeline they share (:mod:`~ingest.ros.container`: role selection, decoding, assembly);
the writers are in :mod:`ingest.ros.write`."""
