"""The process loops, without ROS: what an actor and a learner decide (ActorLoop, LearnerLoop),
episodes in this process (LocalRunner) and the in-process replay and learner. The top floor of
core.
"""
