"""The graph's Fast DDS profile: middleware settings that rclpy's QoS cannot express, for the node processes.

``fastdds_profiles.xml`` (next to this module) is the default DataWriter profile
of every process of the graph (``use_graph_profile``, called before
``rclpy.init`` by ``colpitts_graph.node_support.spin_nodes`` and the recorder;
the launcher's is ``colpitts_bringup.transport.run_profile``, which its
processes inherit): a writer heartbeat period of 50 ms instead of Fast DDS's
3 s (the file says why). It changes when the middleware acknowledges and
repairs samples, nothing a subscriber or a recorder sees: topics, types and QoS
(rmw_fastrtps applies the node's history, depth, reliability and durability
over the profile) stay. It names no transports: those stay ROS 2's (the file
says why).

The recorder adds one participant setting (``udp_user_data_profile``): it takes
user data on UDPv4 only, so that no writer ever pushes into a shared-memory
port of the recorder. Fast DDS unlinks such a port when its listener misses a
1-s health check (a recorder stopped, or starved of the CPU), and a reader that
lost its port got no message again in about 1 run in 10; rmw gives no way to
set that check under LOCALHOST discovery (the XML file says why the graph's
profile names no transports). A UDP socket that overflows while its reader is
away loses datagrams, which the reliable protocol resends once it reads again.

A profile the user names in ``FASTRTPS_DEFAULT_PROFILES_FILE`` (Fast DDS 2.x's
variable) is theirs and is used instead, as it is.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
PROFILES_FILE = Path(__file__).with_name("fastdds_profiles.xml")
PROFILES_NAMESPACE = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
# A participant whose user traffic (its readers' data, its services' requests) arrives on UDPv4 only: a locator
# with no address and no port is every local address at the domain's well-known user port. Discovery, and the
# transports themselves, stay as ROS 2 sets them.
_UDP_USER_DATA_PARTICIPANT = f"""<participant xmlns="{PROFILES_NAMESPACE}" profile_name="colpitts_udp_user_data"
    is_default_profile="true">
  <rtps>
    <defaultUnicastLocatorList>
      <locator><udpv4/></locator>
    </defaultUnicastLocatorList>
  </rtps>
</participant>"""


def use_graph_profile() -> str:
    """Make ``PROFILES_FILE`` this process's Fast DDS default profile unless ``PROFILES_ENV`` names one already;
    the profile file in force. Before the middleware starts (``rclpy.init``): Fast DDS reads it once."""
    return os.environ.setdefault(PROFILES_ENV, str(PROFILES_FILE))


@contextmanager
def udp_user_data_profile() -> Iterator[str]:
    """For the ``with`` block, ``PROFILES_ENV`` names the graph's profile with a default participant that takes user
    data on UDPv4 only (written to a temporary file, removed after the block); the profile file in force. A
    profile already named in ``PROFILES_ENV`` other than the graph's (the user's own, a split run's) is kept as it
    is. Around the process's whole ROS life: Fast DDS reads the file when it makes the first participant."""
    named = os.environ.get(PROFILES_ENV)
    if named and named != str(PROFILES_FILE):
        yield named
        return
    ET.register_namespace("", PROFILES_NAMESPACE)
    profile = ET.parse(PROFILES_FILE).getroot()
    profile.insert(0, ET.fromstring(_UDP_USER_DATA_PARTICIPANT))
    with tempfile.TemporaryDirectory(prefix="colpitts_dds_profile_") as directory:
        path = Path(directory) / PROFILES_FILE.name
        path.write_text(ET.tostring(profile, encoding="unicode", xml_declaration=True))
        os.environ[PROFILES_ENV] = str(path)
        try:
            yield str(path)
        finally:
            if named is None:
                os.environ.pop(PROFILES_ENV, None)
            else:
                os.environ[PROFILES_ENV] = named
