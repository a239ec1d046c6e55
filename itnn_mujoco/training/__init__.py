"""Training runs: the trial loop and ``train()``, results, checkpoints, recordings."""
