"""Analysis of recorded runs (MCAP bags in the rosbag2 layout): info, report, figures, play, export, recover."""
