"""MAVLink 2 over UDP/TCP, PX4-flavoured (docs/mavlink.md): a link per endpoint (link.py) and
its microservices (services/)."""

import os

# pymavlink picks its wire version at import time; this package speaks MAVLink 2 only
os.environ.setdefault("MAVLINK20", "1")
