# The small 2-D point mass of myoe_sim_bridge/envs/point_mass.py behind the robot interface (a fast
# environment for tests and CPU runs). Options the point mass does not take must stay unset.
#   ./myoe run myoe_sim_bridge sim_bridge --ros-args --params-file <this file>
#   ./myoe run myoe_sim_bridge scripted_expert --ros-args --params-file <this file>
sim_bridge:
  ros__parameters:
    robot: pointmass
    task: reach
    seed: 0
    max_episode_steps: 0           # 0: the point mass's own episode length
    use_state: true
    frame_id: pointmass

scripted_expert:
  ros__parameters:
    episodes: 5
    noise_std: 0.0
    seed: 0
    reset_seed: -1
    robot: pointmass
