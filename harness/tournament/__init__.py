"""The tournament: its configuration, the match's game, the driver that runs every match, resuming."""
