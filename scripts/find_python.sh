# Sourced by setup and lock: finds the Python 3.12 interpreter that ROS 2 Jazzy's wheels and the
# simulators need, or explains what to install. Prints the interpreter's path on stdout.

myoe_is_py312() {
  "$@" -c 'import sys, venv; assert sys.version_info[:2] == (3, 12)' >/dev/null 2>&1
}

myoe_find_python312() {
  local candidate root
  if [ -n "${MYOE_PYTHON:-}" ]; then
    if myoe_is_py312 "$MYOE_PYTHON"; then echo "$MYOE_PYTHON"; return 0; fi
    echo "error: MYOE_PYTHON=$MYOE_PYTHON is not a working Python 3.12 with the venv module." >&2
    return 1
  fi
  for candidate in python3.12 /usr/bin/python3.12 /usr/local/bin/python3.12; do
    if command -v "$candidate" >/dev/null 2>&1 && myoe_is_py312 "$candidate"; then
      command -v "$candidate"; return 0
    fi
  done
  # pyenv: its python3.12 shim refuses to run unless 3.12 is selected, so ask for the real path.
  if command -v pyenv >/dev/null 2>&1; then
    root="$(pyenv root)"
    for candidate in $(ls -d "$root"/versions/3.12.*/bin/python3.12 2>/dev/null | sort -V -r); do
      if myoe_is_py312 "$candidate"; then echo "$candidate"; return 0; fi
    done
  fi
  cat >&2 <<'MSG'
error: Python 3.12 (ROS 2 Jazzy's own) was not found, or it lacks the venv module.
  Ubuntu 24.04:   sudo apt-get install python3.12 python3.12-venv python3.12-dev
  Debian/other:   install it with pyenv (pyenv install 3.12) or from python.org,
                  or point MYOE_PYTHON at a python3.12 binary.
MSG
  return 1
}
