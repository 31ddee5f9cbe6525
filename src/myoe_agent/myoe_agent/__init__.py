"""MYOE agent: the QMoP-SSM world model, preference-regret behaviour learning, and the nodes."""
