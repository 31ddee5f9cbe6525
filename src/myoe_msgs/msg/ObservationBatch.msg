# The observations of a sim bridge that steps N > 1 environments of one task in lockstep
# (parameter num_envs), published on `observation_batch` after every batched step. With N = 1
# the bridge publishes plain Observation messages on `observation` instead. A bridge with
# `groups` G > 1 steps its envs in G groups of N / G, each published as its own batch as soon
# as its actions have arrived (the simulator steps one group while the actor computes another's).

std_msgs/Header header            # stamp: when the batch was taken; frame_id: robot name

uint32 first_env                  # the env of observations[0]: env first_env + i at index i
                                  # (0, and all N envs, unless the bridge steps in groups)
Observation[] observations        # one per environment of the batch (N, or N / G in groups);
                                  # episode_id is unique across the environments
