"""ROS-side shared pieces of the graph: topic and service names, QoS profiles, parameter-service client API."""
