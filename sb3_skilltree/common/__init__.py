"""Building blocks shared across the package: argument checks, package paths, torch layers, a replay buffer."""
