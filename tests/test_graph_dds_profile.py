"""The graph's Fast DDS profile (colpitts_graph.dds_profile): a node process's writer has a sample acknowledged by a
reader in another process within its heartbeat period (50 ms) instead of Fast DDS's 3 s, the process's transports
are the ones ROS 2 gives it (one shared-memory transport, not two), and a user's own profile is left in force."""

from __future__ import annotations

import subprocess
import sys

from rclpy.node import Node
from std_msgs.msg import String

from colpitts_graph import dds_profile
from colpitts_graph.topics import RING_QOS

TOPIC = "dds_profile_probe"
# A writer in another process: matched with this test's reader, it publishes one sample and says whether the reader
# acknowledged it within 2 s. A reader acknowledges in answer to a heartbeat only: Fast DDS's default period is
# 3 s, the graph's 50 ms.
WRITER = f"""
import sys, time
import rclpy
from rclpy.duration import Duration
from std_msgs.msg import String
from colpitts_graph.dds_profile import use_graph_profile
from colpitts_graph.topics import RING_QOS
if sys.argv[1] == "graph":
    use_graph_profile()
rclpy.init()
node = rclpy.create_node("dds_profile_writer")
publisher = node.create_publisher(String, "{TOPIC}", RING_QOS)
deadline = time.monotonic() + 60
while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
    time.sleep(0.01)
time.sleep(0.5)  # past the heartbeat that follows the match
publisher.publish(String(data="probe"))
print(publisher.wait_for_all_acked(Duration(seconds=2)))
"""


# A node process with the graph's profile under the discovery range the graph runs with by default: how many
# shared-memory transports its participant made. Each SHM transport maps a segment of its own, /dev/shm/fastrtps_<id>
# (the ports it listens on are fastrtps_port<N>).
SHM_SEGMENTS = """
import os, rclpy
from colpitts_graph.dds_profile import use_graph_profile
use_graph_profile()
rclpy.init()
node = rclpy.create_node("dds_profile_transports")
segments = {os.path.realpath(f"/proc/self/fd/{fd}") for fd in os.listdir("/proc/self/fd")}
print(sum(os.path.basename(s).startswith("fastrtps_") and "port" not in s for s in segments))
"""


def test_a_node_process_under_localhost_discovery_has_one_shared_memory_transport(monkeypatch):
    # rmw_fastrtps (8.4.3) appends its own SHM and UDPv4 transports to a profile's under LOCALHOST: a profile that
    # names transports of its own gave every node process two of each, every message sent and received twice.
    monkeypatch.delenv(dds_profile.PROFILES_ENV, raising=False)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    result = subprocess.run(
        [sys.executable, "-c", SHM_SEGMENTS], capture_output=True, text=True, timeout=120, check=True
    )
    assert result.stdout.split()[-1] == "1"


def _acknowledged_within_2_s(profile: str) -> bool:
    result = subprocess.run(
        [sys.executable, "-c", WRITER, profile], capture_output=True, text=True, timeout=120, check=True
    )
    assert "XMLPARSER" not in result.stdout + result.stderr  # Fast DDS read the profile without complaint
    return result.stdout.split()[-1] == "True"


def test_a_node_process_writer_is_acknowledged_within_its_heartbeat_period(context):
    node = Node("dds_profile_reader")
    try:
        node.create_subscription(String, TOPIC, lambda _: None, RING_QOS)  # acknowledges from the DDS threads
        assert _acknowledged_within_2_s("graph")
        assert not _acknowledged_within_2_s("default")  # the same writer at Fast DDS's 3 s
    finally:
        node.destroy_node()


def test_the_graph_profile_is_the_default_and_a_users_own_is_kept(monkeypatch):
    monkeypatch.delenv(dds_profile.PROFILES_ENV, raising=False)
    assert dds_profile.use_graph_profile() == str(dds_profile.PROFILES_FILE)
    assert dds_profile.PROFILES_FILE.is_file()
    monkeypatch.setenv(dds_profile.PROFILES_ENV, "/etc/users_own_profiles.xml")
    assert dds_profile.use_graph_profile() == "/etc/users_own_profiles.xml"
