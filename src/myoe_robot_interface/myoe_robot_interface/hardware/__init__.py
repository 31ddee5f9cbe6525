"""Shared pieces of the hardware drivers: safety layer, robot-interface node base, camera."""
