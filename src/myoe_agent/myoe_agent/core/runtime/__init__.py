"""The agent runtime: the Agent (acting, training, checkpoints), building it from its settings,
weights on the wire, batches for an update and their prefetch, metrics. Imports conf, data,
model and replay below it.
"""
