"""The DDS transport of a run over several hosts: UDP receive sockets with room for a burst (a Fast DDS profile).

Between hosts the data goes over UDP (shared memory joins the processes of one host only). A socket gets the
kernel's default receive buffer (``net.core.rmem_default``, 208 KiB here: a few hundred of the ring's small
datagrams), so a reader whose process is off the CPU for a moment on a busy machine loses datagrams from the other
host (``Udp: RcvbufErrors``). On a reliable topic each loss is repaired, by resending, and the samples after it
wait. In 20-s 1-kHz split runs here the recorder on the driver's host, fed the master's states and /clock from the
other host, lost 180-163,617 datagrams a run at its socket; with this profile, none in the runs where no other
real-time load held the CPUs for seconds. So each process of a split run gets the graph's Fast DDS profile
(``colpitts_graph.dds_profile``: its writers' settings) with a UDP transport that asks for ``RECEIVE_BUFFER_BYTES``
(the kernel grants at most ``net.core.rmem_max``: raise it on the hosts to get them), beside a shared-memory
transport as Fast DDS's default one. A profile of the user's own (``FASTRTPS_DEFAULT_PROFILES_FILE``) is left
alone, and so is another RMW; a run on one host gets the graph's profile as it is.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from colpitts_bringup.config import RunConfig
from colpitts_graph.dds_profile import PROFILES_ENV, PROFILES_FILE

RECEIVE_BUFFER_BYTES = 4 << 20
FAST_DDS_RMW = "rmw_fastrtps_cpp"
_NAMESPACE = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
# Added to the graph's own profile (colpitts_graph.dds_profile): the transports first, which the participant names.
# Under --discovery localhost rmw_fastrtps appends its own SHM and UDPv4 transports to these (the graph's profile
# names none for that reason); a split run has them beside its own.
_SPLIT_RUN_PARTS = f"""<profiles xmlns="{_NAMESPACE}">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_with_room</transport_id>
      <type>UDPv4</type>
      <receiveBufferSize>{RECEIVE_BUFFER_BYTES}</receiveBufferSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>shared_memory</transport_id>
      <type>SHM</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="colpitts_split_run" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>udp_with_room</transport_id>
        <transport_id>shared_memory</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>"""


def split_run_profile() -> str:
    """The text of a split run's profile: the graph's (``PROFILES_FILE``, its writers' settings) with the UDP
    transport of ``RECEIVE_BUFFER_BYTES`` and a shared-memory one as the participants' default."""
    ET.register_namespace("", _NAMESPACE)
    profile = ET.parse(PROFILES_FILE).getroot()
    profile.extend(ET.fromstring(_SPLIT_RUN_PARTS))
    return ET.tostring(profile, encoding="unicode", xml_declaration=True)


@contextmanager
def run_profile(config: RunConfig, *, run_dir: Path) -> Iterator[str]:
    """For the ``with`` block, ``PROFILES_ENV`` in this process's environment (the processes it starts inherit it)
    names the run's Fast DDS profile, and the block gets its path: the user's own if the environment names one; a
    split run's (``split_run_profile``, written into ``run_dir``) if the run spans hosts (``config`` is a member's,
    or a driver's with remote nodes) on Fast DDS; else the graph's (``PROFILES_FILE``). Before the launcher's
    participant: it reads the profile once. The environment is restored after: a launcher run in-process leaves
    its caller's as it was."""
    own = os.environ.get(PROFILES_ENV)
    if own:
        yield own
        return
    spans_hosts = config.join or bool(config.remote_nodes)
    fast_dds = os.environ.get("RMW_IMPLEMENTATION", FAST_DDS_RMW) == FAST_DDS_RMW
    profile = PROFILES_FILE
    if spans_hosts and fast_dds:
        profile = run_dir / "fastdds_profiles.xml"
        profile.write_text(split_run_profile())
    os.environ[PROFILES_ENV] = str(profile)
    try:
        yield str(profile)
    finally:
        os.environ.pop(PROFILES_ENV, None)
