"""Reports and figures of a pipeline run."""
