# The observations of a sim bridge that steps N > 1 environments of one task in lockstep
# (parameter num_envs), published on `observation_batch` after every batched step. With N = 1
# the bridge publishes plain Observation messages on `observation` instead.

std_msgs/Header header            # stamp: when the batch was taken; frame_id: robot name

Observation[] observations        # one per environment, env i at index i (always N of them);
                                  # episode_id is unique across the environments
