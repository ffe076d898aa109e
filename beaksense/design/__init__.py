"""Design tools: predicted accuracy, design checks, an optimiser and Monte-Carlo sweeps."""
