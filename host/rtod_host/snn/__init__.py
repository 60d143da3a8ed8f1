"""SNN backends of the host: the network (network.py), the chip's arithmetic
(fixed.py), the in-process replica (reference.py, default), pyNN.nest
(nest_backend.py), SpiNNaker (spinnaker_backend.py) and firing windows
(windows.py). See docs/snn.md."""
from __future__ import annotations

from .base import Backend, Recording
from .network import NetworkError, NetworkSpec
from .registry import BACKENDS, DEFAULT_BACKEND, load_network, make_backend

__all__ = ["Backend", "Recording", "NetworkSpec", "NetworkError", "load_network", "make_backend", "BACKENDS",
           "DEFAULT_BACKEND"]
