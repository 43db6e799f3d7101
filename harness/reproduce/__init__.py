"""Reproducing the committed runs: ``lfd-arena regenerate`` and the generated result tables."""
