"""Processes around the engine: the command line, threads, signals, link and Zenoh wiring."""
