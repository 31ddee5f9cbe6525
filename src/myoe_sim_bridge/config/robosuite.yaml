# robosuite 1.5 Lift and Door with a Panda arm (OSC_POSE delta control, 7-d action) behind the
# robot interface, with the paper's settings: sparse reward, horizon 1000, the cube's / door's
# pose re-drawn by robosuite's placement sampler at every reset.
#   ./myoe run myoe_sim_bridge sim_bridge --ros-args --params-file <this file>
#   ./myoe run myoe_sim_bridge scripted_expert --ros-args --params-file <this file>
sim_bridge:
  ros__parameters:
    robot: robosuite
    task: Lift                     # Lift | Door
    seed: 0                        # seeds robosuite's generator (placements, initial joints)
    max_episode_steps: 0           # actions per episode; 0: 1000 simulator steps / action_repeat
    action_repeat: 1
    cameras: ["agentview"]         # frontview, birdview, agentview, sideview, robot0_robotview,
                                   # robot0_eye_in_hand; leave the key out for state only
    image_size: 64                 # the reference used 84
    use_state: true                # object-state then robot0_proprio-state (names in get_spec)
    reward: sparse                 # sparse / success: 1 on success, else 0; dense: robosuite's
                                   # shaped reward (reward_shaping=True)
    terminate_on_success: false
    control_freq: 20               # controller steps per second
    hard_reset: false              # true: robosuite rebuilds its model at every reset (slow)
    frame_id: robosuite

scripted_expert:
  ros__parameters:
    episodes: 5
    noise_std: 0.0
    seed: 0
    reset_seed: -1
    robot: robosuite
    task: Lift
