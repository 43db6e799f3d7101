"""Reliability: faults, full disks, bad input, security, long runs."""
