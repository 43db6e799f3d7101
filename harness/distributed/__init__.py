"""The Ray layer: the expert, learner, evaluator and recorder actors and what their workers do."""
