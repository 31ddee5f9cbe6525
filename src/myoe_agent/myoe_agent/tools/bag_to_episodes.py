"""Convert demonstration bags into episode files for the replay server.

  ./myoe run myoe_agent bag_to_episodes bags/button-press-v3 --out runs/demos/button-press-v3
  ./myoe run myoe_agent bag_to_episodes BAG [BAG ...] --out DIR [--spec spec.json]
      [--cameras a,b] [--robot R] [--task T] [--not-expert] [--overwrite] [--allow-truncated]

Each bag is a rosbag2 MCAP folder (as record_demo writes it, or `ros2 bag record -s mcap`) or
one .mcap file. Every complete episode becomes DIR/<bag>_ep<index>.safetensors. Exit status:
0 all converted; 1 a bag is unusable (the message names the problem; nothing of that bag is
written); 3 some episodes were truncated and skipped (the complete ones are written).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from myoe_agent.bags.converter import ConversionReport, convert_bag
from myoe_agent.bags.errors import BagError
from myoe_agent.core.spec import RobotSpec

EXIT_ERROR, EXIT_TRUNCATED = 1, 3


def convert_bags(bags: Sequence[str | Path], out_dir: str | Path, spec: RobotSpec | None = None,
                 *, limit: int | None = None, cameras: Sequence[str] | None = (),
                 is_expert: bool = True, progress: bool = True,
                 overwrite: bool = True) -> list[Path]:
    """Convert bags into out_dir and return the episode files written (at most `limit` in all).
    `cameras` are the recorded cameras to keep: by default none (state-only episodes, what the
    main job's state-only runs load); None keeps every recorded camera. BagError names what is
    wrong with a bag. (The command line keeps every camera unless --cameras says otherwise.)"""
    written: list[Path] = []
    for bag in bags:
        left = None if limit is None else limit - len(written)
        if left is not None and left <= 0:
            break
        report = convert_bag(bag, out_dir, spec, is_expert=is_expert, progress=progress,
                             overwrite=overwrite, cameras=cameras, limit=left)
        print(summary(report), flush=True)
        written.extend(report.files)
    return written


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="bag_to_episodes", description=__doc__.split("\n")[0])
    parser.add_argument("bags", nargs="+", type=Path, help="bag folders or .mcap files")
    parser.add_argument("--out", type=Path, required=True, help="folder for the episode files")
    parser.add_argument("--spec", type=Path, help="RobotSpec JSON to check the bags against "
                        "(needed for bags without a recorded spec)")
    parser.add_argument("--cameras", help="comma-separated cameras to keep (empty: state "
                        "only; default: all recorded)")
    parser.add_argument("--robot", help="fail unless the bag was recorded on this robot")
    parser.add_argument("--task", help="fail unless the bag was recorded for this task")
    parser.add_argument("--not-expert", action="store_true", help="label the episodes as the "
                        "agent's own, not as expert demonstrations")
    parser.add_argument("--overwrite", action="store_true", help="replace existing files")
    parser.add_argument("--allow-truncated", action="store_true", help="exit 0 even if "
                        "truncated episodes were skipped")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser.parse_args(argv)


def load_spec(path: Path | None) -> RobotSpec | None:
    if path is None:
        return None
    try:
        return RobotSpec.from_dict(json.loads(path.read_text()))
    except (OSError, ValueError, TypeError) as err:
        raise BagError(f"--spec {path}: not a readable RobotSpec JSON ({err})") from None


def summary(report: ConversionReport) -> str:
    successes = sum(e.metadata["success"] for e in report.episodes)
    lines = [f"{report.bag}: {len(report.episodes)} episodes, {report.steps} steps, "
             f"{successes} successful -> {report.files[0].parent if report.files else '-'}"]
    lines += [f"  truncated, skipped: {t}" for t in report.truncated]
    lines += [f"  warning: {w}" for w in report.warnings]
    return "\n".join(lines)


def check_identity(report: ConversionReport, robot: str | None, task: str | None) -> None:
    for field, wanted in (("robot", robot), ("task", task)):
        have = getattr(report.spec, field)
        if wanted is not None and have != wanted:
            raise BagError(f"{report.bag}: recorded for {field} {have!r}, expected {wanted!r}")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    truncated = False
    try:
        spec = load_spec(args.spec)
        cameras = None if args.cameras is None else [c for c in args.cameras.split(",") if c]
        for bag in args.bags:
            report = convert_bag(bag, args.out, spec, is_expert=not args.not_expert,
                                 progress=not args.quiet, overwrite=args.overwrite,
                                 cameras=cameras,
                                 check=lambda r: check_identity(r, args.robot, args.task))
            print(summary(report))
            truncated = truncated or bool(report.truncated)
    except BagError as err:
        print(f"bag_to_episodes: error: {err}", file=sys.stderr)
        return EXIT_ERROR
    if truncated and not args.allow_truncated:
        print("bag_to_episodes: some episodes were truncated and skipped (see above)",
              file=sys.stderr)
        return EXIT_TRUNCATED
    return 0


if __name__ == "__main__":
    sys.exit(main())
