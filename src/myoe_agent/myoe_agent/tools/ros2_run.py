"""`ros2 run PKG EXE [args]` without ros2cli: find the executable through the ament index, at
<prefix>/lib/<PKG>/<EXE> as ros2cli does, and replace this process with it."""

from __future__ import annotations

import os
import sys

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


def executables(package: str) -> list[str]:
    lib = os.path.join(get_package_prefix(package), "lib", package)
    if not os.path.isdir(lib):
        return []
    return sorted(n for n in os.listdir(lib) if os.access(os.path.join(lib, n), os.X_OK))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2:
        print("usage: ros2_run PKG EXE [args...]", file=sys.stderr)
        return 2
    package, name, rest = argv[0], argv[1], argv[2:]
    try:
        found = executables(package)
    except PackageNotFoundError:
        print(f"package '{package}' not found (is the workspace built and sourced?)",
              file=sys.stderr)
        return 1
    if name not in found:
        print(f"no executable '{name}' in package '{package}'; it has: {', '.join(found)}",
              file=sys.stderr)
        return 1
    exe = os.path.join(get_package_prefix(package), "lib", package, name)
    os.execv(exe, [exe] + rest)
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
