# An action for the robot interface, published on `action` by the actor (or an expert).

std_msgs/Header header            # stamp: when the action was computed

uint64 episode_id                 # the observation's episode this action answers
uint32 step                       # the observation's step this action answers
float32[] values                  # RobotSpec.action_dim values, in [action_low, action_high]
uint64 policy_version             # version of the weights that produced it (0: none / expert)
