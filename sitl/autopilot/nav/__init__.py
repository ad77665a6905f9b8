"""Navigator modes: one module per flight mode, registered in sitl.autopilot.nav.registry."""
