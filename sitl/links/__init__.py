"""Adapters between the simulation and the outside world; they never reach into physics."""
