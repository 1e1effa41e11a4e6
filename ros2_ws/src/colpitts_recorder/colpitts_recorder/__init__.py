"""Recorder node writing MCAP bags in the rosbag2 layout, and recovery of damaged bags."""
