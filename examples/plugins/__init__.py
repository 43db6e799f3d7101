"""A plug-in attack and a plug-in defence, run by name (docs/plugins.md)."""
