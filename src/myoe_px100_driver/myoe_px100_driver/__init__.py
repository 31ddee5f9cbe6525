"""Trossen PincherX-100 (Dynamixel Protocol 2.0) behind the MYOE robot interface."""
