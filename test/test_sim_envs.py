"""The sim bridge's envs without ROS: registry, goals re-drawn per reset, sparse reward, action
repeat, episode length, Kitchen noise, state-only without rendering, upright images."""

import mujoco
import numpy as np
import pytest

from myoe_sim_bridge.envs.options import EnvOptions
from myoe_sim_bridge.envs.registry import make_env, valid_tasks
from myoe_sim_bridge.envs.rendering import CameraRenderer, upright
from myoe_sim_bridge.experts.registry import make_expert

# --- registry --------------------------------------------------------------------------------


def test_unknown_task_error_lists_the_valid_ones():
    with pytest.raises(ValueError) as err:
        make_env("metaworld", "button-push-v3")
    message = str(err.value)
    assert "button-push-v3" in message and "button-press-v3" in message
    assert "window-close-v3" in message and "reach-v3" in message


def test_unknown_robot_and_option_are_named():
    with pytest.raises(ValueError, match="valid robots: metaworld, robosuite, kitchen"):
        make_env("mujoco", "reach")
    with pytest.raises(ValueError, match="unknown option.*'control_freq'"):
        make_env("metaworld", "reach-v3", control_freq=20)
    with pytest.raises(ValueError, match="reward must be one of"):
        make_env("metaworld", "reach-v3", reward="shaped")
    with pytest.raises(ValueError, match="no camera.*'nope'.*corner2"):
        make_env("metaworld", "reach-v3", cameras=("nope",))


def test_every_metaworld_v3_task_is_offered_and_a_few_build():
    tasks = valid_tasks("metaworld")
    assert len(tasks) == 50 and all(t.endswith("-v3") for t in tasks)
    for task in ("button-press-v3", "drawer-open-v3", "peg-insert-side-v3"):
        env = make_env("metaworld", task)
        try:
            obs = env.reset()
            assert env.spec.task == task and env.spec.state_dim == 39
            assert env.spec.action_dim == 4 and env.spec.max_episode_steps == 500
            assert obs["state"].shape == (39,) and obs["images"] == {}
            assert len(env.spec.joint_names) == 7
        finally:
            env.close()


def test_other_robots_list_their_tasks():
    assert valid_tasks("robosuite") == ["Door", "Lift"]
    assert valid_tasks("kitchen") == ["kettle", "light_switch", "microwave", "slide_cabinet"]
    env = make_env("kitchen", "light switch")  # gymnasium-robotics' spelling is accepted
    try:
        assert env.spec.task == "light_switch" and env.spec.goal_description
    finally:
        env.close()


def test_options_are_checked():
    with pytest.raises(ValueError, match="action_repeat"):
        EnvOptions(action_repeat=0)
    with pytest.raises(ValueError, match="observations would be empty"):
        EnvOptions(use_state=False)


# --- goals, rewards, episodes ----------------------------------------------------------------


def test_metaworld_draws_a_new_goal_at_every_reset_and_a_seed_reproduces_them():
    def goals(seed, n=4):
        env = make_env("metaworld", "reach-v3", seed=seed)
        try:
            out = []
            for _ in range(n):
                obs = env.reset()
                out.append(env.goal_position)
                np.testing.assert_allclose(obs["state"][36:39], env.goal_position, atol=1e-5)
            return np.array(out)
        finally:
            env.close()

    first = goals(0)
    assert len({tuple(np.round(g, 6)) for g in first}) == 4  # four different goals
    np.testing.assert_array_equal(first, goals(0))
    assert not np.allclose(first, goals(1))


def test_metaworld_goal_can_be_hidden():
    env = make_env("metaworld", "reach-v3", goal_observable=False)
    try:
        obs = env.reset()
        assert np.all(obs["state"][36:39] == 0) and np.any(env.goal_position != 0)
    finally:
        env.close()


def test_robosuite_lift_places_the_cube_anew_at_every_reset():
    env = make_env("robosuite", "Lift", seed=0)
    try:
        names = env.spec.state_names
        index = [names.index(f"cube_pos_{i}") for i in range(3)]
        cubes = [env.reset()["state"][index] for _ in range(3)]
        assert len({tuple(np.round(c, 5)) for c in cubes}) == 3
        assert env.spec.action_dim == 7 and env.spec.max_episode_steps == 1000
        seeded = env.reset(seed=7)["state"][index]
        env.reset()
        np.testing.assert_allclose(env.reset(seed=7)["state"][index], seeded)
    finally:
        env.close()


def test_sparse_reward_is_success_minus_one_on_metaworld():
    env = make_env("metaworld", "button-press-v3", seed=0)
    expert = make_expert("metaworld", "button-press-v3")
    try:
        obs = env.reset()
        expert.reset(env)
        assert obs["reward"] == 0.0
        rewards, successes = [], []
        while not obs["is_last"] and len(rewards) < 150:
            obs = env.step(expert.act(obs))
            rewards.append(obs["reward"])
            successes.append(obs["success"])
        assert any(successes) and not all(successes)
        np.testing.assert_array_equal(rewards, np.array(successes, float) - 1.0)
    finally:
        env.close()


def test_success_reward_and_action_repeat_sum_over_repeats():
    env = make_env("metaworld", "button-press-v3", seed=0, reward="success", action_repeat=2,
                   max_episode_steps=120)
    expert = make_expert("metaworld", "button-press-v3")
    try:
        obs = env.reset()
        expert.reset(env)
        rewards = []
        while not obs["is_last"]:
            obs = env.step(expert.act(obs))
            rewards.append(obs["reward"])
            assert obs["reward"] in (0.0, 1.0, 2.0) and bool(obs["reward"]) <= obs["success"]
        assert len(rewards) == 120 and 2.0 in rewards
        assert env.env.curr_path_length == 240  # two simulator steps per action
        with pytest.raises(RuntimeError, match="after the episode's last observation"):
            env.step(np.zeros(4))
    finally:
        env.close()


def test_terminate_on_success_ends_the_episode_as_terminal():
    env = make_env("metaworld", "button-press-v3", terminate_on_success=True)
    expert = make_expert("metaworld", "button-press-v3")
    try:
        obs = env.reset()
        expert.reset(env)
        while not obs["is_last"]:
            obs = env.step(expert.act(obs))
        assert obs["is_terminal"] and obs["success"] and env.steps < 500
    finally:
        env.close()


def test_wrong_actions_raise():
    env = make_env("metaworld", "reach-v3")
    try:
        env.reset()
        with pytest.raises(ValueError, match="takes 4 action values, got 3"):
            env.step(np.zeros(3))
        with pytest.raises(ValueError, match="non-finite"):
            env.step(np.array([0.0, np.nan, 0.0, 0.0]))
    finally:
        env.close()


def test_kitchen_action_noise_switches_the_reference_ratios():
    def trajectory(seed, noise):
        env = make_env("kitchen", "microwave", seed=seed, action_noise=noise)
        try:
            assert env.env.robot_env.robot_noise_ratio == (0.01 if noise else 0.0)
            assert env.env.object_noise_ratio == (5e-4 if noise else 0.0)
            env.reset()
            return np.array([env.step(np.full(9, 0.3))["state"] for _ in range(10)])
        finally:
            env.close()

    np.testing.assert_allclose(trajectory(0, False), trajectory(1, False))
    assert not np.allclose(trajectory(0, True), trajectory(1, True))


# --- observations and rendering --------------------------------------------------------------


def test_state_only_never_renders():
    env = make_env("metaworld", "reach-v3")
    try:
        obs = env.reset()
        for _ in range(3):
            obs = env.step(np.zeros(4))
        assert obs["images"] == {} and env._renderer is None
    finally:
        env.close()


def _hand_row(model, data, camera, upside_down, body_prefixes):
    """Mean image row of the pixels that show the named robot hand (segmentation render)."""
    renderer = mujoco.Renderer(model, 64, 64)
    try:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera=camera)
        seg = upright(renderer.render(), upside_down)
    finally:
        renderer.close()
    hand = [g for g in range(model.ngeom)
            if model.body(model.geom_bodyid[g]).name.startswith(body_prefixes)]
    is_geom = seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM
    rows = np.nonzero(np.isin(seg[..., 0], hand) & is_geom)[0]
    assert len(rows) > 5, "the hand is not in view"
    return rows.mean()


@pytest.mark.rendering
@pytest.mark.parametrize("robot,task,camera,hand,move,steps", [
    ("metaworld", "reach-v3", "corner2", ("right_l6", "right_hand", "rightclaw", "leftclaw"),
     np.array([0.0, 0.0, 1.0, 0.0]), 20),
    ("robosuite", "Lift", "agentview", ("gripper0",), np.array([0, 0, -1.0, 0, 0, 0, 0]), 3),
])
def test_images_are_upright(robot, task, camera, hand, move, steps):
    env = make_env(robot, task, cameras=(camera,))
    try:
        obs = env.reset()
        image = obs["images"][camera]
        assert image.shape == (64, 64, 3) and image.dtype == np.uint8 and image.std() > 5
        renderer = env._renderer
        flip = renderer.upside_down[camera]
        assert flip == (robot == "metaworld")  # Meta-World's corner cameras hang upside down
        np.testing.assert_array_equal(renderer.render()[camera],
                                      upright(renderer.render_raw(camera), flip))
        model, data = env._render_scene()
        before = _hand_row(model, data, camera, flip, hand)
        for _ in range(steps):
            env.step(move)  # the hand goes up (down) in the world ...
        after = _hand_row(model, data, camera, flip, hand)
        up = move[2] > 0
        assert (after < before - 2) if up else (after > before + 2), \
            f"... and must go {'up' if up else 'down'} in the image: row {before} -> {after}"
    finally:
        env.close()


def test_upright_is_a_half_turn_not_a_mirror():
    image = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    np.testing.assert_array_equal(upright(image, True), np.rot90(image, 2))
    assert upright(image, False) is image


def test_camera_renderer_rejects_unknown_cameras():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><camera name='c' pos='0 0 1'/><geom size='.1'/></worldbody>"
        "</mujoco>")
    data = mujoco.MjData(model)
    with pytest.raises(ValueError, match="unknown camera.*'d'"):
        CameraRenderer(model, data, ["d"], 8, 8)


@pytest.mark.slow
@pytest.mark.rendering
def test_robosuite_hard_reset_gets_a_new_cheap_renderer():
    env = make_env("robosuite", "Door", cameras=("agentview",), hard_reset=True)
    try:
        env.reset()
        first_model, first_renderer = env._render_scene()[0], env._renderer
        obs = env.reset()  # robosuite builds a new MjModel here
        model = env._render_scene()[0]
        assert model is not first_model and env._renderer is not first_renderer
        assert model.vis.quality.shadowsize == 0 and model.vis.quality.offsamples == 0
        assert obs["images"]["agentview"].std() > 5
    finally:
        env.close()
