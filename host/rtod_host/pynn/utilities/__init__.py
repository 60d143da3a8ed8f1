"""sPyNNaker's `spynnaker.pyNN.utilities` helpers a script uses, for
rtod_host.pynn: `from rtod_host.pynn.utilities import neo_convertor`."""
from . import neo_convertor

__all__ = ["neo_convertor"]
