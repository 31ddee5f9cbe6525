"""The model math in plain torch: networks, distributions, the encoder, the QMoP-SSM, the world
model and its loss, the actor-critic and the preference regret, imagination, the baselines'
models, the regret probe. Imports only conf and data below it.
"""
