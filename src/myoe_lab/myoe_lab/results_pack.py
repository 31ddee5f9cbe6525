"""A grid's per-episode files in one archive: keep docs/results/ readable.

  ./myoe run myoe_lab pack_results docs/results/metaworld-100k docs/results/regret/screen-default

Each cell of a grid (a directory with a run.json) keeps its run.json (the summary people read
and the tools compare) and, as written, its results.csv (one row per episode), learner_metrics.csv
and evaluate.log. This moves those three of every cell under a directory into one
`episodes.tar.gz` there, as `<cell path>/<file>` (a pack already there is kept and added to; a
cell packed again replaces its members), and deletes them from the cells. The archive is
deterministic (sorted, no times or owners), so packing the same files twice gives the same
bytes. `open_text` reads a cell's file where it is or from the nearest pack above it, so the
report and the curves read packed and unpacked cells alike.
"""

from __future__ import annotations

import argparse
import functools
import gzip
import io
import sys
import tarfile
from pathlib import Path

PACK = "episodes.tar.gz"
PACKED = ("results.csv", "learner_metrics.csv", "evaluate.log")


def pack(directory: Path) -> tuple[int, int]:
    """Pack the per-episode files of every cell under `directory`; (cells, files) packed."""
    directory = Path(directory)
    members = _read_pack(directory / PACK)
    cells = files = 0
    for run_json in sorted(directory.rglob("run.json")):
        found = [run_json.parent / name for name in PACKED if (run_json.parent / name).exists()]
        cells += bool(found)
        for path in found:
            members[path.relative_to(directory).as_posix()] = path.read_bytes()
            files += 1
    if not files:
        return 0, 0
    _write_pack(directory / PACK, members)
    for run_json in directory.rglob("run.json"):
        for name in PACKED:
            (run_json.parent / name).unlink(missing_ok=True)
    return cells, files


def _read_pack(path: Path) -> dict[str, bytes]:
    if not path.exists():
        return {}
    return dict(_members(path, path.stat().st_mtime_ns))


@functools.lru_cache(maxsize=4)
def _members(path: Path, mtime_ns: int) -> dict[str, bytes]:
    """An archive's members, read once while the file is unchanged (a report reads every cell
    of a grid from one pack)."""
    with tarfile.open(path, "r:gz") as tar:
        return {m.name: tar.extractfile(m).read() for m in tar.getmembers() if m.isfile()}


def _write_pack(path: Path, members: dict[str, bytes]) -> None:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w", format=tarfile.PAX_FORMAT) as tar:
        for name in sorted(members):
            info = tarfile.TarInfo(name)
            info.size, info.mode = len(members[name]), 0o644
            tar.addfile(info, io.BytesIO(members[name]))
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(gzip.compress(buffer.getvalue(), compresslevel=9, mtime=0))
    tmp.replace(path)


def open_text(path: str | Path):
    """`path` opened for reading text, or, when it is not there, its member of the nearest
    episodes.tar.gz above it; FileNotFoundError when neither holds it."""
    path = Path(path)
    if path.exists():
        return open(path, newline="")
    for parent in path.parents:
        archive = parent / PACK
        if archive.exists():
            members = _read_pack(archive)
            name = path.relative_to(parent).as_posix()
            if name in members:
                return io.StringIO(members[name].decode(), newline="")
    raise FileNotFoundError(f"{path} is neither there nor in an {PACK} above it")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("directories", nargs="+", type=Path,
                        help="grids (each packs every cell below it into its own pack)")
    args = parser.parse_args(argv)
    for directory in args.directories:
        if not directory.is_dir():
            print(f"[pack] {directory} is not a directory", file=sys.stderr)
            return 2
        cells, files = pack(directory)
        print(f"[pack] {directory}: {files} files of {cells} cells into {directory / PACK}"
              if files else f"[pack] {directory}: nothing to pack")
    return 0


if __name__ == "__main__":
    sys.exit(main())
