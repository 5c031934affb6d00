"""configs: see README."""
