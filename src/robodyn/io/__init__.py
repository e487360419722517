"""Loaders and writers: URDF, Denavit-Hartenberg tables."""
