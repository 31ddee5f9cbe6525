# Franka Kitchen (gymnasium-robotics FrankaKitchen-v1, one task per robot) behind the robot
# interface, with the paper's settings: noise on the robot's actions (robot_noise_ratio 0.01,
# object_noise_ratio 5e-4), 280-step episodes, the task's language goal in get_spec.
#   ./myoe run myoe_sim_bridge sim_bridge --ros-args --params-file <this file>
#   ./myoe run myoe_sim_bridge scripted_expert --ros-args --params-file <this file>
sim_bridge:
  ros__parameters:
    robot: kitchen
    task: microwave                # kettle | light_switch | microwave | slide_cabinet
    seed: 0                        # seeds the noise
    max_episode_steps: 0           # actions per episode; 0: 280 simulator steps / action_repeat
    action_repeat: 1
    cameras: ["default"]           # "default": gymnasium-robotics' viewer pose; the model's own
                                   # are left_cap, right_cap; leave the key out for state only
    image_size: 64
    use_state: true                # the 59-d state: robot qpos/qvel (9+9), objects (21+20)
    action_noise: true             # false: no robot/object noise
    reward: sparse                 # sparse / success / dense: 1 while the task is done, else 0
    terminate_on_success: false
    frame_id: kitchen

scripted_expert:
  ros__parameters:
    episodes: 5
    noise_std: 0.0
    seed: 0
    reset_seed: -1
    robot: kitchen
    task: microwave
