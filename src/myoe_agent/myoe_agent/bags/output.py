"""The converter's output folder, written all at once: the episode files (and a RobotSpec when a
mapping made one) go to a temporary folder next to the output, are fsynced, and the folder is
then moved into place. A run that fails leaves the output as it was; `overwrite` replaces the
whole earlier set (no stale episode files of a longer conversion survive)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from myoe_agent.bags.errors import BagError
from myoe_agent.bags.metadata import fsync_dir

EPISODE_SUFFIX = ".safetensors"
SPEC_FILE = "robot_spec.json"
OWNED_SUFFIXES = (EPISODE_SUFFIX, ".json")


def check_target(out: Path, overwrite: bool) -> None:
    """BagError, before anything is read or written, if `out` cannot take the output."""
    if out.exists() and not out.is_dir():
        raise BagError(f"--out {out} is a file, not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return
    if not overwrite:
        raise BagError(f"--out {out} exists and is not empty; --overwrite replaces the whole "
                       f"folder")
    foreign = sorted(p.name for p in out.iterdir()
                     if not (p.is_file() and p.name.endswith(OWNED_SUFFIXES)))
    if foreign:
        raise BagError(f"--out {out} holds files that are not episode files {foreign[:5]}; "
                       f"--overwrite replaces only a folder of converted episodes")


def episode_name(bag: Path, index: int) -> str:
    return f"{bag.name}_ep{index:03d}{EPISODE_SUFFIX}"


def write_output(out: str | Path, episodes: Sequence[tuple[str, Any, dict[str, Any]]], *,
                 overwrite: bool, extra: Mapping[str, str] | None = None) -> list[Path]:
    """Write (file name, episode, metadata) triples and `extra` text files (name -> text) as
    the folder `out`, atomically; returns the episode paths in `out`."""
    from myoe_agent.core.data.episode_io import save_episode

    out = Path(out)
    check_target(out, overwrite)
    names = [name for name, _, _ in episodes]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise BagError(f"two bags give the same episode file names {twice[:3]}; convert bags "
                       f"with different folder names")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.converting-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        for name, episode, metadata in episodes:
            save_episode(tmp / name, episode, metadata)
        for name, text in (extra or {}).items():
            (tmp / name).write_text(text, encoding="utf8")
        for path in tmp.iterdir():
            with open(path, "rb") as f:
                os.fsync(f.fileno())
        fsync_dir(tmp)
        _swap(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    fsync_dir(out.parent)
    return [out / name for name in names]


def _swap(tmp: Path, out: Path) -> None:
    """Put tmp in out's place; an earlier out is removed only once the new one is there."""
    if not out.exists():
        os.replace(tmp, out)
        return
    old = out.parent / f".{out.name}.replaced-{os.getpid()}"
    shutil.rmtree(old, ignore_errors=True)
    os.replace(out, old)
    try:
        os.replace(tmp, out)
    except OSError:
        os.replace(old, out)
        raise
    shutil.rmtree(old, ignore_errors=True)
