# Summary of one finished episode, published by the actor on `episode_result`.

std_msgs/Header header

string actor                      # name of the actor node
uint64 episode_id
string mode                       # "train" or "eval"
uint64 train_episodes             # train episodes finished by this actor so far (this included)
uint64 eval_episodes              # eval episodes finished by this actor so far (this included)
uint64 env_steps                  # environment steps taken by this actor so far
float32 episode_return
bool success                      # succeeded at any step of the episode
uint32 length                     # steps (actions) in the episode
uint64 policy_version             # weights in use at the end of the episode
