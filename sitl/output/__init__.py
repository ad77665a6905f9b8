"""Writing results: CSV logs and plots."""
