"""One simulated world across processes and machines, on the Zenoh bus: a coordinator
(clock, membership) and workers (each a `sitl run` with N vehicles)."""

# a world step of 5 control periods (20 ms at 250 Hz) is the period of the vehicles' default
# 50 Hz state stream: the workers see each other's states as often as with a step per
# period, for a fifth of the clock messages (here, not in protocol: the CLI reads it cheaply)
DEFAULT_SYNC_PERIODS = 5
