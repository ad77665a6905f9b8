"""Eclipse Zenoh world bus: vehicle state out, commands in, key layout in keys.py."""
