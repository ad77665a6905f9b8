"""Rigid-body quadrotor physics: pure functions over arrays (no sockets, no threads, no wall clock)."""
