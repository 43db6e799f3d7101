"""The lfd-arena harness: CLI, sweeps, Ray actors, games and tournaments."""
