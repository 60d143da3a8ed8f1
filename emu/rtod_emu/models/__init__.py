"""Physical and link models of the emulator: pure units on integer-ns virtual time.

Each model takes and returns timestamped data and never touches a board; the
scheduler glues them to the boards.  See docs/emulator-models.md.
"""
from .uart import UartChannel, UartCounters, frame_edges, pin_frames
from .spike_line import SpikeLine, SpikeLineCounters
from .udp_net import UdpNetwork, Delivery, LinkCounters
from .udp_real import LoopbackUdpPort, UdpBindError, DEFAULT_PEERS
from .hcsr04 import HcSr04, HcSr04Counters, Echo, Ping, speed_of_sound
from .profiles import ProfileSource, US_PER_CM, cm_to_tof_us, tof_us_to_cm
from . import profiles
from .world import (Arena, Box, RayHit, Pose, Collision, MotorPins, DiffDrive,
                    SonarArenaSource)

__all__ = [
    "UartChannel", "UartCounters", "frame_edges", "pin_frames",
    "SpikeLine", "SpikeLineCounters",
    "UdpNetwork", "Delivery", "LinkCounters",
    "LoopbackUdpPort", "UdpBindError", "DEFAULT_PEERS",
    "HcSr04", "HcSr04Counters", "Echo", "Ping", "speed_of_sound",
    "ProfileSource", "US_PER_CM", "cm_to_tof_us", "tof_us_to_cm", "profiles",
    "Arena", "Box", "RayHit", "Pose", "Collision", "MotorPins", "DiffDrive", "SonarArenaSource",
]
