"""The simulation loop: the only place where time advances."""
