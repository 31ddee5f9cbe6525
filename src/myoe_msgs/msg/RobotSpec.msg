# What a robot interface offers: the answer of `get_spec`. The actor, replay server and learner
# build their models and checks from it, so a sim bridge and a driver are interchangeable.

string robot                      # "metaworld", "robosuite", "kitchen", "px100", "7bot", ...
string task                       # task name, e.g. "button-press-v3"
string goal_description           # human-readable goal / task description

uint32 state_dim                  # length of Observation.state
string[] state_names              # optional names of the state entries
string[] camera_names             # cameras in every Observation
uint32 image_height
uint32 image_width
uint32 goal_dim                   # length of Observation.goal (0: no goal vector)

uint32 action_dim
float32[] action_low              # action_dim values
float32[] action_high             # action_dim values

float32 control_rate_hz           # 0: lockstep (simulation)
uint32 max_episode_steps          # actions per episode before truncation
string[] joint_names
float32[] joint_lower             # radians (or metres), one per joint_names entry
float32[] joint_upper
