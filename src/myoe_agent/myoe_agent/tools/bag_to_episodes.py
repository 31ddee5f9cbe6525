"""Convert demonstration bags into episode files for the replay server.

  ./myoe run myoe_agent bag_to_episodes bags/button-press-v3 --out runs/demos/button-press-v3
  ./myoe run myoe_agent bag_to_episodes BAG [BAG ...] --out DIR [--spec spec.json]
      [--cameras a,b] [--robot R] [--task T] [--not-expert] [--overwrite] [--allow-truncated]
  ./myoe run myoe_agent bag_to_episodes BAG [BAG ...] --out DIR --mapping mapping.yaml

Each bag is a rosbag2 folder (MCAP as record_demo writes it or `ros2 bag record` does, or
sqlite3) or one .mcap file. Every complete episode becomes DIR/<bag>_ep<index>.safetensors; the
whole folder is written at once (a temporary folder next to it, then moved into place), and
only after every bag was read. Exit status: 0 all converted; 1 a bag is unusable or DIR cannot
be written (the message names the problem; nothing is written); 3 some episodes were dropped
(truncated or damaged; the complete ones are written) or a file is damaged, unless
--allow-truncated.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from myoe_agent.bags.converter import ConversionReport, output_files, read_episodes
from myoe_agent.bags.errors import BagError
from myoe_agent.bags.foreign import read_mapped
from myoe_agent.bags.mapping import load_mapping
from myoe_agent.bags.output import SPEC_FILE, check_target, write_output
from myoe_robot_interface.spec import RobotSpec

EXIT_ERROR, EXIT_TRUNCATED = 1, 3


def convert_bags(bags: Sequence[str | Path], out_dir: str | Path, spec: RobotSpec | None = None,
                 *, limit: int | None = None, cameras: Sequence[str] | None = (),
                 is_expert: bool = True, progress: bool = True,
                 overwrite: bool = True) -> list[Path]:
    """Convert bags into out_dir and return the episode files written (at most `limit` in all).
    `cameras` are the recorded cameras to keep: by default none (state-only episodes, what the
    main job's state-only runs load); None keeps every recorded camera. BagError names what is
    wrong with a bag. (The command line keeps every camera unless --cameras says otherwise.)"""
    check_target(Path(out_dir), overwrite)
    reports: list[ConversionReport] = []
    left = limit
    for bag in bags:
        if left is not None and left <= 0:
            break
        report = read_episodes(bag, spec, is_expert=is_expert, progress=progress,
                               cameras=cameras)
        if left is not None:
            report.episodes = report.episodes[:left]
            left -= len(report.episodes)
        reports.append(report)
    written = write_output(out_dir, [f for r in reports for f in output_files(r)],
                           overwrite=overwrite)
    for report in reports:
        report.files = [Path(out_dir) / name for name, _, _ in output_files(report)]
        print(summary(report), flush=True)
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
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output "
                        "folder (of episode files) as a whole")
    parser.add_argument("--allow-truncated", action="store_true", help="exit 0 even if "
                        "damaged or truncated episodes were dropped (the complete ones are "
                        "written either way)")
    parser.add_argument("--mapping", type=Path, help="YAML mapping for bags of standard topics "
                        "(JointState, Image, ...): which topics are state, cameras, actions, "
                        "episodes and success (docs/demos.md, 'Bring your own bag'); the "
                        "RobotSpec it makes is written to DIR/robot_spec.json")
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
    """What was kept (each episode: file, steps, success) and what was dropped, and why."""
    successes = sum(e.metadata["success"] for e in report.episodes)
    lines = [f"{report.bag}: {len(report.episodes)} episodes kept, {len(report.truncated)} "
             f"dropped; {report.steps} steps, {successes} successful -> "
             f"{report.files[0].parent if report.files else '-'}"]
    lines += [f"  kept: episode {e.metadata['episode_index']} (id {e.metadata['episode_id']}, "
              f"{e.metadata['bag_file']}): {e.metadata['steps']} steps, "
              f"{'successful' if e.metadata['success'] else 'not successful'}"
              for e in report.episodes]
    lines += [f"  dropped: {t}" for t in report.truncated]
    lines += [f"  damaged: {d}" for d in report.damage]
    lines += [f"  warning: {w}" for w in report.warnings]
    return "\n".join(lines)


def check_identity(report: ConversionReport, robot: str | None, task: str | None) -> None:
    for field, wanted in (("robot", robot), ("task", task)):
        have = getattr(report.spec, field)
        if wanted is not None and have != wanted:
            raise BagError(f"{report.bag}: recorded for {field} {have!r}, expected {wanted!r}")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        check_target(args.out, args.overwrite)
        mapping = load_mapping(args.mapping) if args.mapping is not None else None
        if mapping is not None and (args.spec is not None or args.cameras is not None):
            raise BagError("--mapping makes the RobotSpec and names the cameras; leave out "
                           "--spec and --cameras")
        spec = load_spec(args.spec)
        cameras = None if args.cameras is None else [c for c in args.cameras.split(",") if c]
        reports = []
        for bag in args.bags:
            if mapping is not None:
                report = read_mapped(bag, mapping, is_expert=not args.not_expert,
                                     progress=not args.quiet)
            else:
                report = read_episodes(bag, spec, is_expert=not args.not_expert,
                                       progress=not args.quiet, cameras=cameras)
            check_identity(report, args.robot, args.task)
            reports.append(report)
        extra = {SPEC_FILE: reports[0].spec.to_json() + "\n"} if mapping is not None else None
        files = write_output(args.out, [f for r in reports for f in output_files(r)],
                             overwrite=args.overwrite, extra=extra)
    except BagError as err:
        print(f"bag_to_episodes: error: {err}", file=sys.stderr)
        return EXIT_ERROR
    except OSError as err:  # the output cannot be written (permissions, a full disk)
        print(f"bag_to_episodes: error: {err.filename or args.out}: {err.strerror or err}",
              file=sys.stderr)
        return EXIT_ERROR
    dropped = damaged = 0
    for report in reports:
        report.files = [args.out / name for name, _, _ in output_files(report)]
        print(summary(report))
        dropped += len(report.truncated)
        damaged += len(report.damage)
    print(f"bag_to_episodes: {len(files)} episodes written to {args.out}, {dropped} dropped, "
          f"{damaged} integrity problems")
    if (dropped or damaged) and not args.allow_truncated:
        print(f"bag_to_episodes: {dropped} episodes were dropped and {damaged} integrity "
              f"problems found (see above); the complete episodes were written. "
              f"--allow-truncated accepts that (exit 0)", file=sys.stderr)
        return EXIT_TRUNCATED
    return 0


if __name__ == "__main__":
    sys.exit(main())
