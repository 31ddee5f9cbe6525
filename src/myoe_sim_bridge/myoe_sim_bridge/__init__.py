"""Simulators (Meta-World, robosuite, Franka Kitchen) behind the MYOE robot interface."""
