# Weights of the acting part of the agent (encoder, world-model filter, policy head), published
# by the learner on a transient-local topic. The payload is a safetensors file in memory: no code
# runs when it is loaded, and the actor checks names, shapes and dtypes against its own model.

std_msgs/Header header

uint64 version                    # increases with every publication; 0 is never sent
uint64 learner_step               # learner updates done when these weights were taken
string config_hash                # hash of the agent config; the actor refuses another config
string checksum                   # sha256 hex digest of payload
string format                     # "safetensors"
uint8[] payload
