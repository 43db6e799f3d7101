"""Reports of a run: report.md, plots, number formatting and where a run was measured."""
