# One observation of the robot interface (sim bridge or hardware driver), published on
# `observation` after every step (lockstep sim) or at the control rate (hardware).

std_msgs/Header header            # stamp: when the observation was taken; frame_id: robot name

uint64 episode_id                 # unique per episode of this robot node
uint32 step                       # 0 on the first observation of an episode

float32[] state                   # the state vector (RobotSpec.state_dim values); may be empty
string[] camera_names             # names of the images below, same order and length
sensor_msgs/Image[] images        # rgb8 camera images, upright, one per camera_names entry
float32[] goal                    # goal vector, if the task exposes one (RobotSpec.goal_dim)

float32 reward                    # reward of the transition that led here (0 on is_first)
bool success                      # the task's success signal at this step (not latched)
bool is_first                     # first observation of an episode
bool is_last                      # last observation of an episode (terminal or truncated)
bool is_terminal                  # the episode ended in a terminal state (no bootstrap)
