"""Learning on the point mass (a goal drawn anew every episode, sparse reward, five scripted
demos): the `tiny` preset of MYOE must reach 0.8 success over the last 20 evaluation episodes in
under 3 minutes of CPU; Drm-BC, MBC and the model-free PPO-BC and LAIfO run through the same
harness (numbers printed, no bar). To keep CI short the baselines get MYOE_BASELINE_BUDGET_S
seconds (default 40: they must run and evaluate) and CI runs Drm-BC and MBC (MYOE_BASELINES
names others); their learning numbers come from MYOE_BASELINE_BUDGET_S=165, MYOE's budget.

Run with `-s` to see the progress lines and the numbers: ./myoe test test/test_core_learning.py
-m slow -s
"""

import os
import time

import pytest

from myoe_agent.core.agent import Agent
from myoe_agent.core.config import load_config
from myoe_agent.core.point_mass import PointMassEnv, PointMassExpert
from myoe_agent.core.train_loop import train_online

PRESET = "tiny"
BUDGET_S = 165.0  # training and the 20 final evaluation episodes, inside the 3-minute limit
BASELINE_BUDGET_S = float(os.environ.get("MYOE_BASELINE_BUDGET_S", "40"))
# CI runs the two model-based ones; MYOE_BASELINES=dreamer_bc,mbc,ppo_bc,laifo adds the
# model-free ones (each has its own unit tests in test_core_ppo_bc.py / test_core_laifo.py)
BASELINES = os.environ.get("MYOE_BASELINES", "dreamer_bc,mbc").split(",")
UPDATES_PER_ENV_STEP = 0.5  # the loop's train ratio: one update every two environment steps


def learn(agent_name: str, seed: int = 0, budget_s: float = BUDGET_S, **overrides):
    env = PointMassEnv(seed=seed + 1)
    runtime = load_config(PRESET, agent_name).runtime
    ratio = UPDATES_PER_ENV_STEP * runtime.batch_size * runtime.sequence_length
    agent = Agent(load_config(PRESET, agent_name, {"runtime.train_ratio": ratio, **overrides}),
                  env.spec, seed=seed)
    start = time.monotonic()
    result = train_online(agent, env, PointMassExpert(), budget_s=budget_s, pretrain=150,
                          eval_every=2, final_eval=20, seed=seed)
    seconds = time.monotonic() - start
    print(f"\n{agent_name}: success over the last 20 evaluation episodes "
          f"{result.success_rate(20):.2f} (train episodes, last 20: "
          f"{sum(result.train_success[-20:]) / max(1, len(result.train_success[-20:])):.2f}); "
          f"{result.updates} train steps, {result.env_steps} env steps, "
          f"{len(result.train_success)} episodes, {seconds:.0f} s")
    return result, seconds


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_myoe_learns_the_point_mass_in_under_3_minutes():
    # one optimiser step on the main and positive batches together ("joint", ~1.8x faster on
    # this CPU than the reference's two steps): with two steps the 3-minute budget left the
    # test at 0.7-0.8 on a slow day, still rising
    result, seconds = learn("myoe", **{"runtime.positive_update": "joint"})
    assert seconds < 180.0
    assert len(result.eval_success) >= 20
    assert result.success_rate(20) >= 0.8


@pytest.mark.slow
@pytest.mark.timeout(400)
@pytest.mark.parametrize("baseline", BASELINES)
def test_baselines_run_through_the_same_harness(baseline):
    result, seconds = learn(baseline, budget_s=BASELINE_BUDGET_S)
    assert seconds < BASELINE_BUDGET_S + 15.0 and len(result.eval_success) >= 20
    assert result.updates > 0
