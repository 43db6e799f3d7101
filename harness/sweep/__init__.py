"""The sweep: the paper's Table 1 and Figure 3, every learner variant against every attack."""
