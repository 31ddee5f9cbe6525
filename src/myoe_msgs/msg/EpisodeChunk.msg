# A run of consecutive steps of one episode, from the actor (or the demo loader) to the replay
# server. Columns are NamedTensors of length T along axis 0: "state", "image/<camera>",
# "goal", "action", "reward", "success", "is_first", "is_last", "is_terminal".
# The action at row t is the one taken after observation t (zeros on the last row), as the
# policy drew it: the Action message carried it clipped to the robot's bounds.

std_msgs/Header header

string source                     # who sent it: actor name, or "demo:<file>"
uint64 episode_id                 # unique for this source
uint32 chunk_index                # 0, 1, 2, ... within the episode; the server checks order
bool is_final                     # the episode ends with this chunk
bool is_expert                    # expert demonstration (always kept as a positive episode)
string mode                       # "train" or "eval" (eval episodes are not stored)
NamedTensor[] columns
