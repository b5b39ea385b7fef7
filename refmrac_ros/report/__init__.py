"""Metrics and plots of runs, offline or recorded."""
