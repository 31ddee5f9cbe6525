"""Learning on the point mass (a goal drawn anew every episode, sparse reward, five scripted
demos): the `tiny` preset of MYOE must reach 0.8 success over the 20 evaluation episodes of its
final policy after a fixed 3,500 training env steps (150 pretraining updates, then one update
every two env steps: 1,900 updates), however fast or busy the machine is; wall time is printed,
never asserted. Drm-BC, MBC and the model-free PPO-BC and LAIfO run through the same harness
(numbers printed, no bar): to keep CI short they get MYOE_BASELINE_ENV_STEPS steps (default 500:
they must run and evaluate) and CI runs Drm-BC and MBC (MYOE_BASELINES names others); their
learning numbers come from MYOE_BASELINE_ENV_STEPS=3500, MYOE's budget.

Run with `-s` to see the progress lines and the numbers: ./myoe test test/test_core_learning.py
-m slow -s
"""

import os
import time

import pytest

from myoe_agent.core.conf.config import load_config
from myoe_agent.core.runtime.agent import Agent
from myoe_lab.train_online import train_online
from myoe_sim_bridge.envs.point_mass import PointMassEnv, PointMassExpert

PRESET = "tiny"
# 3,000 steps reached 0.85 here (seed 0, 1,625 updates, still rising: 1.00 train success over
# its last 10 episodes), 2,000 steps 0.3
ENV_STEPS = 3_500
BASELINE_ENV_STEPS = int(os.environ.get("MYOE_BASELINE_ENV_STEPS", "500"))
# CI runs the two model-based ones; MYOE_BASELINES=dreamer_bc,mbc,ppo_bc,laifo adds the
# model-free ones (each has its own unit tests in test_core_ppo_bc.py / test_core_laifo.py)
BASELINES = os.environ.get("MYOE_BASELINES", "dreamer_bc,mbc").split(",")
UPDATES_PER_ENV_STEP = 0.5  # the loop's train ratio: one update every two environment steps


def learn(agent_name: str, seed: int = 0, env_steps: int = ENV_STEPS, **overrides):
    env = PointMassEnv(seed=seed + 1)
    runtime = load_config(PRESET, agent_name).runtime
    ratio = UPDATES_PER_ENV_STEP * runtime.batch_size * runtime.sequence_length
    agent = Agent(load_config(PRESET, agent_name, {"runtime.train_ratio": ratio, **overrides}),
                  env.spec, seed=seed)
    start = time.monotonic()
    result = train_online(agent, env, PointMassExpert(), env_steps=env_steps, pretrain=150,
                          eval_every=2, final_eval=20, seed=seed)
    seconds = time.monotonic() - start
    print(f"\n{agent_name}: success over the last 20 evaluation episodes "
          f"{result.success_rate(20):.2f} (train episodes, last 20: "
          f"{sum(result.train_success[-20:]) / max(1, len(result.train_success[-20:])):.2f}); "
          f"{result.updates} train steps, {result.env_steps} env steps, "
          f"{len(result.train_success)} episodes, {seconds:.0f} s")
    return result, seconds


@pytest.mark.slow
@pytest.mark.timeout(1200)  # ~5 min on a quiet 2-core machine; a hang, not a slow day, fails
def test_myoe_learns_the_point_mass_in_a_fixed_number_of_steps():
    # one optimiser step on the main and positive batches together ("joint", ~1.8x faster on
    # this CPU than the reference's two steps, so the test fits CI)
    result, _ = learn("myoe", **{"runtime.positive_update": "joint"})
    assert result.env_steps >= ENV_STEPS and result.updates == 150 + result.env_steps // 2
    assert len(result.eval_success) >= 20
    assert result.success_rate(20) >= 0.8


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("baseline", BASELINES)
def test_baselines_run_through_the_same_harness(baseline):
    result, _ = learn(baseline, env_steps=BASELINE_ENV_STEPS)
    assert len(result.eval_success) >= 20
    assert result.updates == 150 + result.env_steps // 2
