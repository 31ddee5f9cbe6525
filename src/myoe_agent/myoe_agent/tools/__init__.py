"""Command-line tools: main job, bringup, demo conversion, benchmarks."""
