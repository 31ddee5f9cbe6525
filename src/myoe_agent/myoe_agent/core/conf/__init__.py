"""The configuration floor: the agent config and its checks, the presets, the settings idiom and
the one train ratio. Imports nothing of core above it.
"""
