"""Studies built from training runs: comparisons against other controllers."""
