"""The regret probe: can a learned MYOE agent's preference regret act? (issue 29)

  ./myoe run myoe_lab regret_probe docs/results/regret/screen-default/coffee-pull-v3/myoe/seed0

Reads a finished in-process cell that kept its model (protocol keep_model: agent.safetensors and
replay/ in the run directory), samples `--batches` batches of the learner's batch size and
sequence length from the replay's main table, imagines from each exactly as an update does
(core/model/regret_probe.py) and prints a table of, per imagined step:

  r^o, r^p, r^p - r^o (eq. 9's regret) and D(p(s^p), p(s^o)) (regret_form latent): their mean,
  std within a batch, std of the batch means across batches, correlation with r^o, and
  sensitivity to the actions (mean |change| when the imagined actions are perturbed by
  N(0, perturb^2), the same latent noise and starts; 0 where the quantity cannot depend on them)

how much the regret changes the advantages the policy is trained on (correlation with and
without the term, and the std of the change relative to theirs), and whether the policy reads
s^p (mean |change| of its mode when s^p is permuted). The figures go
to <cell>/regret_probe.json (or --json). Several cells: one table each, and with --summary CSV
one row per cell.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from myoe_lab.in_process_run import MODEL_FILE

FIGURES = ("mean", "std", "across_std", "corr_rep", "sensitivity")
ROWS = {"reward_rep": "r^o", "reward_pref": "r^p", "regret_reward": "r^p - r^o",
        "regret_latent": "D(p(s^p), p(s^o))"}


def probe_cell(cell: Path, batches: int = 8, seed: int = 0, perturb: float = 0.3) -> dict:
    """The probe's figures for one cell directory (see the module docstring)."""
    from myoe_agent.core.data import checkpoint as ckpt
    from myoe_agent.core.loops.in_process import in_process_replay
    from myoe_agent.core.model.regret_probe import QUANTITIES, probe_batch
    from myoe_agent.core.runtime.agent import Agent
    from myoe_robot_interface.spec import RobotSpec

    model_file, replay_dir = cell / MODEL_FILE, cell / "replay"
    if not model_file.is_file() or not replay_dir.is_dir():
        raise FileNotFoundError(f"{cell}: no {MODEL_FILE} and replay/ here; the probe reads "
                                "an in-process cell run with protocol keep_model: true")
    if batches < 1:
        raise ValueError(f"--batches must be at least 1, got {batches}")
    _, meta = ckpt.read(model_file)
    spec = RobotSpec.from_dict(meta["spec"])
    agent = Agent.load_checkpoint(model_file, spec)
    demos = tuple(str(p) for p in [cell / "demos"] if p.is_dir())
    replay = in_process_replay(spec, str(replay_dir), seed, demos)
    per_batch = []
    for b in range(batches):
        result = replay.sample("main", agent.batch_size, agent.sequence_length, 0.0)
        if not result.ready:
            raise RuntimeError(f"{cell}: the replay gave no batch: {result.message}")
        tensors = agent.batch_tensors(result.sequences.columns)
        per_batch.append(probe_batch(agent.model, tensors, seed + b, perturb))
    cfg = agent.config
    figures = {q: {"mean": _mean(per_batch, f"mean/{q}"), "std": _mean(per_batch, f"std/{q}"),
                   "across_std": float(np.std([f[f"mean/{q}"] for f in per_batch])),
                   "corr_rep": _mean(per_batch, f"corr_rep/{q}"),
                   "sensitivity": _mean(per_batch, f"sensitivity/{q}")} for q in QUANTITIES}
    run = _read_json(cell / "run.json")
    return {"cell": str(cell), "agent": run.get("protocol", {}).get("agent"),
            "task": run.get("protocol", {}).get("task"), "seed": run.get("protocol", {})
            .get("seed"), "updates": agent.step,
            "success_first_n": run.get("success_first_n"),
            "success_last_n": run.get("success_last_n"),
            "preference_core": cfg.ssm.preference_core, "policy_input": cfg.heads.policy_input,
            "regret_form": cfg.behaviour.regret_form, "regret_norm": cfg.behaviour.regret_norm,
            "regret_scale": cfg.behaviour.regret_scale, "batches": batches, "perturb": perturb,
            "seed_probe": seed, "figures": figures,
            "reroll_error": max(f["reroll_error"] for f in per_batch),
            "advantage_corr": _mean(per_batch, "advantage_corr"),
            "advantage_change": _mean(per_batch, "advantage_change"),
            "policy_pref_sensitivity": _mean(per_batch, "policy_pref_sensitivity")}


def _mean(rows: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in rows]))


def _read_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def table(result: dict) -> str:
    """The short table printed per cell."""
    head = (f"{result['cell']}: {result['agent']} on {result['task']} seed {result['seed']}, "
            f"{result['updates']} updates; core {result['preference_core']}, policy input "
            f"{result['policy_input']}, regret {result['regret_form']} x "
            f"{result['regret_scale']}{' (normalised)' if result['regret_norm'] else ''}")
    lines = [head, f"{'':>20} {'mean':>9} {'std':>9} {'across':>9} {'corr r^o':>9} "
                   f"{'d/da':>9}"]
    for q, label in ROWS.items():
        f = result["figures"][q]
        lines.append(f"{label:>20} " + " ".join(f"{f[k]:9.4f}" for k in FIGURES))
    lines.append(f"advantages with the regret against without: corr "
                 f"{result['advantage_corr']:.3f}, std of the change / std "
                 f"{result['advantage_change']:.3f}")
    lines.append(f"policy reads s^p: mean |d mode| {result['policy_pref_sensitivity']:.4f}; "
                 f"re-roll error {result['reroll_error']:.2g}; d/da: actions + N(0, "
                 f"{result['perturb']}^2), {result['batches']} batches")
    return "\n".join(lines)


def summary_row(result: dict) -> dict:
    row = {k: result[k] for k in ("cell", "agent", "task", "seed", "preference_core",
                                  "policy_input", "regret_form", "regret_norm", "regret_scale",
                                  "success_first_n", "success_last_n",
                                  "advantage_corr", "advantage_change",
                                  "policy_pref_sensitivity")}
    for q in ROWS:
        for k in FIGURES:
            row[f"{k}/{q}"] = round(result["figures"][q][k], 6)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("cells", nargs="+", type=Path, help="run directories (keep_model)")
    parser.add_argument("--batches", type=int, default=8, help="replay batches (default 8)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the probe's draws")
    parser.add_argument("--perturb", type=float, default=0.3,
                        help="std of the action perturbation (actions in [-1, 1]; default 0.3)")
    parser.add_argument("--json", type=Path, default=None,
                        help="where the figures go (one cell; default <cell>/regret_probe.json)")
    parser.add_argument("--summary", type=Path, default=None, help="a CSV, one row per cell")
    args = parser.parse_args(argv)
    if args.json is not None and len(args.cells) > 1:
        parser.error("--json names one file: give one cell, or use --summary")
    rows = []
    for cell in args.cells:
        try:
            result = probe_cell(cell, args.batches, args.seed, args.perturb)
        except (FileNotFoundError, ValueError, RuntimeError) as err:
            print(f"[regret_probe] {err}", file=sys.stderr)
            return 1
        out = args.json or cell / "regret_probe.json"
        out.write_text(json.dumps(result, indent=2) + "\n")
        print(table(result), flush=True)
        rows.append(summary_row(result))
    if args.summary is not None:
        args.summary.parent.mkdir(parents=True, exist_ok=True)
        with args.summary.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
