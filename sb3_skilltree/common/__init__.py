"""Building blocks shared across the package (torch layers)."""
