"""MAVLink 2 over UDP/TCP, PX4-flavoured (see ../shared/docs/mavlink-contract.md)."""

import os

# pymavlink picks its wire version at import time; this package speaks MAVLink 2 only
os.environ.setdefault("MAVLINK20", "1")
