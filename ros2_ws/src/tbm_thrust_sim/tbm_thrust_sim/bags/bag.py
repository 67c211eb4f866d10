"""MCAP bags in the rosbag2 layout (docs/INTERFACE.md), written and read without ROS: one
import for both sides. Writing: :class:`BagWriter` (:mod:`.writer`); reading:
:class:`BagReader`, :func:`read_messages`, :func:`bag_topics` (:mod:`.reader`); the shared
records, errors and QoS (:mod:`.records`).
"""

from tbm_thrust_control.messages import header as header
from tbm_thrust_sim.bags.reader import BagReader as BagReader
from tbm_thrust_sim.bags.reader import bag_topics as bag_topics
from tbm_thrust_sim.bags.reader import read_messages as read_messages
from tbm_thrust_sim.bags.reader import require_types as require_types
from tbm_thrust_sim.bags.reader import to_dict as to_dict
from tbm_thrust_sim.bags.records import DEFAULT_QOS as DEFAULT_QOS
from tbm_thrust_sim.bags.records import INFINITE as INFINITE
from tbm_thrust_sim.bags.records import MAGIC as MAGIC
from tbm_thrust_sim.bags.records import BagError as BagError
from tbm_thrust_sim.bags.records import BagMessage as BagMessage
from tbm_thrust_sim.bags.records import BagTruncatedWarning as BagTruncatedWarning
from tbm_thrust_sim.bags.records import QosProfile as QosProfile
from tbm_thrust_sim.bags.records import bag_file as bag_file
from tbm_thrust_sim.bags.records import qos_yaml as qos_yaml
from tbm_thrust_sim.bags.writer import BagWriter as BagWriter
