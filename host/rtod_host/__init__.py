"""Host stack of the spiking obstacle-detection robot (runs on the bench PC)."""
__version__ = "0.1.0"
