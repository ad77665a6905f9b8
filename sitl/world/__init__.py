"""One simulated world across processes and machines, on the Zenoh bus: a coordinator
(clock, membership) and workers (each a `sitl run` with N vehicles)."""
