"""Simulator speed through the bridge's envs (in process, no ROS): steps/s with and without
images, and reset time.

    python -m myoe_sim_bridge.tools.bench_sim                    # one task per simulator
    python -m myoe_sim_bridge.tools.bench_sim --steps 500 --image-size 64 --threads 1

Actions are uniform random within the bounds; each configuration runs `--steps` steps (with
resets when an episode ends) and prints one line.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from myoe_sim_bridge.envs.registry import make_env

CASES = {  # robot: (task, camera)
    "metaworld": ("button-press-v3", "corner2"),
    "robosuite": ("Lift", "agentview"),
    "kitchen": ("microwave", "default"),
}


def bench(robot: str, task: str, cameras: tuple[str, ...], steps: int, image_size: int,
          seed: int = 0) -> dict[str, float]:
    env = make_env(robot, task, cameras=cameras, image_size=image_size, seed=seed)
    rng = np.random.default_rng(seed)
    low, high = np.array(env.spec.action_low), np.array(env.spec.action_high)
    try:
        start = time.perf_counter()
        obs = env.reset()
        reset_s = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(steps):
            if obs["is_last"]:
                obs = env.reset()
            obs = env.step(rng.uniform(low, high))
        elapsed = time.perf_counter() - start
    finally:
        env.close()
    return {"steps_per_s": steps / elapsed, "reset_s": reset_s}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robots", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--threads", type=int, default=0,
                        help="OMP/MKL threads (0: leave as is)")
    args = parser.parse_args(argv)
    if args.threads:
        os.environ["OMP_NUM_THREADS"] = str(args.threads)
    print(f"{'robot':10s} {'task':16s} {'camera':14s} {'steps/s':>8s} {'reset s':>8s}")
    for robot in args.robots:
        task, camera = CASES[robot]
        for cameras in ((), (camera,)):
            result = bench(robot, task, cameras, args.steps, args.image_size)
            label = f"{camera} {args.image_size}px" if cameras else "state only"
            print(f"{robot:10s} {task:16s} {label:14s} {result['steps_per_s']:8.0f} "
                  f"{result['reset_s']:8.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
