"""sitl: a PX4-compatible MAVLink software-in-the-loop quadcopter."""

__version__ = "0.1.0"
