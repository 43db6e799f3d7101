"""Shared constants of the components tests."""

from components.learner_config import LearnerConfig

FAST = LearnerConfig(epochs=1, hidden=(16,), min_updates=50)
"""A learner that fits in a fraction of a second (one epoch, a 16-unit layer)."""
