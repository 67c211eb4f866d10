"""TBM thrust-zone plant, scenarios, MCAP bags and the embedded runner."""
