"""End-to-end tests: the commands on a real local Ray instance."""
