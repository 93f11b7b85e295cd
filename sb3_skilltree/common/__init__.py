"""Building blocks shared across the package: argument checks, package paths, torch layers, a replay buffer,
an action noise on a schedule."""
