"""The paper's two real-arm tasks as protocol robots, each behind its driver node (issue 31).

  robot sevenbot, task reach                  sevenbot_driver on its emulated controller
                                              (myoe_7bot_driver, emulate:=true)
  robot px100, task px100-block-picking       the unchanged px100_driver on the PX100 physics
                                              twin's servo bus (myoe_sim_bridge
                                              px100_twin_driver), success from physics

Both at the arms' real control rate (1 Hz, 10 actions an episode, episodes ending on success)
and in real time: neither emulator is run faster than the clock, so a cell takes the minutes
it would take on the arm. The parameters are those of the two bringup files
(config/bringup_sevenbot_reach.yaml, config/bringup_px100_block_picking.yaml), so a cell runs
what `bringup` runs on the robot, with the emulated device in place of the serial port.

Their demos are recorded by the arm's scripted expert with `demo_shaking` rad of shaking (the
paper's "cascading errors"): the 7Bot's through the driver on its emulator into a rosbag2 bag
with the project's recorder, then converted (record_demos --robot sevenbot); the PX100's on the
twin in this process (the expert reads the block's place from the physics, which the driver's
state does not carry), the twin having the driver's spec.
"""

from __future__ import annotations

import os
from pathlib import Path

SEVENBOT, PX100 = "sevenbot", "px100"
TWIN = "px100_twin"  # the sim bridge's name of the PX100 physics twin
# `./myoe main --task NAME`: the protocol robot and task of each real-arm task name
TASKS = {"sevenbot-reach": (SEVENBOT, "reach"), "px100-block-picking": (PX100,
                                                                        "px100-block-picking")}
TASKS_ROBOTS = (SEVENBOT, PX100)
CONTROL_RATE_HZ = 1.0  # the paper's: 10-step episodes, one action a second
EPISODE_STEPS = 10
EPISODE_WALL_S = 13.5  # an episode and its reset at 1 Hz (measured on the PX100 twin: 12-14 s)
WATCHDOG_S = 1.5  # the bringup files': hold the arm when no action came for 1.5 periods
# The emulated bus answers from a thread of the driver's process: on a loaded machine (cells
# side by side) a reply may wait on the scheduler, and the 16 ms adapter's 34 ms window (at least
# 50 ms emulated) lost servos mid-run. 100 ms: a 202 ms window, still a fifth of a period.
EMULATED_BUS_LATENCY_MS = 100.0
# the 7Bot reach task of config/sevenbot_reach.yaml: one target joint configuration (rad)
SEVENBOT_TARGET = [0.4, 0.5, 0.3, 0.0, -0.3, 0.0]
SEVENBOT_TOLERANCE_RAD = 0.0873  # every arm joint within 5 degrees
SHAKE_HZ = {SEVENBOT: 0.4, PX100: 0.3}  # the experts' shaking frequencies (their defaults)


def robot_node(robot: str, task: str, seed: int, episode_steps: int) -> dict:
    """launch.Graph's `robot` entry (package, executable, parameters) of a driven robot."""
    steps = episode_steps or EPISODE_STEPS
    common = {"control_rate_hz": CONTROL_RATE_HZ, "max_episode_steps": steps,
              "watchdog_timeout_s": WATCHDOG_S, "end_on_success": True}
    if robot == SEVENBOT:
        return {"package": "myoe_7bot_driver", "executable": "sevenbot_driver",
                "parameters": {**common, "emulate": True, "task": task,
                               "target": SEVENBOT_TARGET,
                               "tolerance_rad": SEVENBOT_TOLERANCE_RAD}}
    if robot == PX100:
        return {"package": "myoe_sim_bridge", "executable": "px100_twin_driver",
                "parameters": {**common, "seed": seed, "shutdown_mode": "sleep",
                               "latency_timer_ms": EMULATED_BUS_LATENCY_MS}}
    raise ValueError(f"{robot} is not a driven robot ({SEVENBOT}, {PX100})")


def shaking_options(robot: str, shaking: float) -> dict:
    """The PX100 pick expert's options for `shaking` rad (experts/px100_expert.py)."""
    return {"shake_amplitude": shaking, "shake_hz": SHAKE_HZ[robot]}


def record_sevenbot_demos(out: Path, count: int, seed: int, episode_steps: int,
                          shaking: float) -> Path:
    """`count` demos of the 7Bot's reach expert, shaking `shaking` rad, recorded through the
    driver on its emulator into a bag beside `out` (OUT-bag) and converted into `out`."""
    from myoe_agent.tools import record_demos as recorder

    bag = out.parent / f"{out.name}-bag"
    argv = ["--robot", SEVENBOT, "--episodes", str(count), "--seed", str(seed),
            "--max-episode-steps", str(episode_steps or EPISODE_STEPS),
            "--rate", str(CONTROL_RATE_HZ), "--shake-amplitude", str(shaking),
            "--shake-hz", str(SHAKE_HZ[SEVENBOT]), "--out", str(bag), "--convert-to", str(out),
            "--overwrite"]
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if recorder.main(argv) != 0:
        raise RuntimeError(f"recording the 7Bot's demos failed (record_demos {' '.join(argv)})")
    return out
