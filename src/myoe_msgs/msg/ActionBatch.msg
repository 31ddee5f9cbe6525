# The actions answering one ObservationBatch, published on `action_batch` by the actor.

std_msgs/Header header            # stamp: when the actions were computed

uint32 first_env                  # the answered batch's first_env
Action[] actions                  # one per environment, in the batch's order, each with the
                                  # episode_id and step of the observation it answers; the
                                  # action for an env whose observation was is_last is ignored
                                  # (that env starts its next episode on its own)
