"""Tests of the harness: configuration, sweep, seeds, benchmark, summaries."""
