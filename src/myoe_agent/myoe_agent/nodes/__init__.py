"""Thin rclpy nodes: each converts messages to arrays and calls myoe_agent.core."""
