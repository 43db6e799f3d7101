"""Pure algorithms of lfd-arena: environment, experts, attacks, strategies, distances, learners.

Nothing in this package imports Ray or writes files, so every algorithm is testable on
its own in milliseconds.
"""
