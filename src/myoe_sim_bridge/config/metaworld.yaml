# Meta-World 3.x (Sawyer arm, every "*-v3" task) behind the robot interface, with the paper's
# settings: a new goal from the task's distribution at every reset, sparse reward, 64x64
# camera images, action repeat 2.
#   ./myoe run myoe_sim_bridge sim_bridge --ros-args --params-file <this file>
#   ./myoe run myoe_sim_bridge scripted_expert --ros-args --params-file <this file>
sim_bridge:
  ros__parameters:
    robot: metaworld
    task: button-press-v3          # any Meta-World v3 task; an unknown one lists the valid ones
    seed: 0                        # seeds the goal draws; a reset seed >= 0 re-seeds
    max_episode_steps: 0           # actions per episode; 0: 500 simulator steps / action_repeat
    action_repeat: 2               # simulator steps per action (reward summed, success if any)
    cameras: ["corner2"]           # topview, corner, corner2, corner3, corner4, behindGripper,
                                   # gripperPOV; leave the key out for state only (no rendering)
    image_size: 64                 # square images, cheap rendering (no shadows/MSAA/reflections)
    use_state: true                # the 39-d state (hand, gripper, objects, last frame, goal)
    reward: sparse                 # sparse: success - 1 (the reference); success: 1/0;
                                   # dense: Meta-World's shaped reward
    terminate_on_success: false    # true: the episode ends (is_terminal) at the first success
    goal_observable: true          # goal position in state[36:39] (as MT1); false: zeros there
    frame_id: metaworld

scripted_expert:
  ros__parameters:
    episodes: 5                    # episodes to drive, then exit
    noise_std: 0.0                 # Gaussian noise on the expert's actions (clipped to bounds)
    seed: 0                        # seed of that noise
    reset_seed: -1                 # seed of the first reset; -1 keeps the robot's stream
    robot: metaworld               # refuse to drive another robot ('' accepts any)
    task: button-press-v3
