"""Simulated sensors (IMU, barometer, magnetometer, GPS), each at its own rate and seeded."""
