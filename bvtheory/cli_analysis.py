"""The analysis commands of ``bvtheory`` (attractor, check); they register on import."""
