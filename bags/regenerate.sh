#!/usr/bin/env bash
# Regenerate the shipped demonstrations: five scripted-expert episodes per default task, seeded,
# recorded through sim_bridge -> scripted_expert -> record_demo (see docs/demos.md).
#   bags/regenerate.sh            all tasks
#   bags/regenerate.sh lift       the tasks whose name contains "lift"
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
only="${1:-}"
record() {  # robot task cameras [extra record_demos options]
  local robot="$1" task="$2" cameras="$3"; shift 3
  case "$robot/$task" in *"$only"*) ;; *) return 0;; esac
  "$root/myoe" run myoe_agent record_demos --robot "$robot" --task "$task" \
    --cameras "$cameras" --episodes 5 --seed 0 --noise 0.0 --steps-after-success 10 \
    --out "$root/bags/$robot/$task" --overwrite "$@"
}
record metaworld button-press-v3 corner2
record metaworld drawer-open-v3 corner2
record metaworld window-close-v3 corner2
record metaworld reach-v3 corner2
record robosuite Lift agentview
record kitchen microwave default
