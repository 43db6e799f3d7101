"""A plug-in attack, a plug-in defence and a plug-in learner strategy, run by name
(docs/plugins.md)."""
