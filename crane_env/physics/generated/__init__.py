"""Kernels generated from the declared models (crane_env.physics.declared_crane); do not edit."""
