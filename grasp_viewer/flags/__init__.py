"""The command line's flag groups: the tracker's flags generated from TrackerConfig (tracker_flags), the
perception flags (perception_flags), and the options several commands share and their expansion into a
command's signature (options). They build the plain choices of grasp_viewer.run."""
