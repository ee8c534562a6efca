"""Figures of a pipeline run (:mod:`lfdpipe.report.figures`: constraint extraction, Pais et al. Figs. 8–11)."""
