"""Demonstrations as rosbag2 MCAP bags: the typestore (message definitions and RIHS01 hashes),
an episode-aware writer, a tolerant reader, and the bag -> episode converter.

Nothing here imports rclpy: bags are written and read with `rosbags` (and `mcap`), so the
converter runs wherever those install.
"""
