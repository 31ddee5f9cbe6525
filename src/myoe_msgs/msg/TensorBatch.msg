# A batch of named tensors: the replay server's answer to `sample`, shape [B, T, ...].

std_msgs/Header header
NamedTensor[] tensors
