"""Runtime assets of lfdpipe (the MJCF scene of the grating world), read with ``importlib.resources``."""
