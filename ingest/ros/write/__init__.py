"""Writing ROS 1 bags, ROS 2 bags and MCAP files (:mod:`~ingest.ros.write.bag1`,
:mod:`~ingest.ros.write.bag2`, :mod:`~ingest.ros.write.mcapfile`) through one pipeline
(:mod:`~ingest.ros.write.container`): topics from the streams (:mod:`~ingest.ros.write.encode`,
:mod:`~ingest.ros.write.encode_json`), serialised and merged in time order."""
