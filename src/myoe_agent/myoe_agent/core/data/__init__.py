"""Episodes and checkpoints as data: the episode columns, episode files, the preference labels,
checkpoint files and directories. Imports only conf below it.
"""
