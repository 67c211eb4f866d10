"""TBM thrust-zone controllers: PID baseline, controller registry, metrics."""
