"""Runtime assets of lfdpipe (MJCF scenes, schemas), read with ``importlib.resources``."""
