"""ROS-side shared pieces of the graph: names, QoS, spin loop, node container, node support, heartbeats, publish logs,
signals, parameter services and their client API."""
