"""The agent API the nodes call: act, train, acting weights, checkpoints.

The runtime lives here (device, bf16 autocast, optimiser, gradient clipping, skipped non-finite
updates, random generators); the learning math lives in myoe_model.py (MYOE, Drm-BC),
bc_model.py (MBC baselines), ppo_bc.py and laifo.py (model-free PPO baselines). Actions cross
this API in the robot's own bounds; inside, the models see them normalised to [-1, 1].
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from myoe_agent.core.conf.config import AgentConfig, config_hash
from myoe_agent.core.data import checkpoint as ckpt
from myoe_agent.core.data.episode import LABEL_KEYS
from myoe_agent.core.model.bc_model import BCModel
from myoe_agent.core.model.explore import from_modes
from myoe_agent.core.model.laifo import LAIfOModel
from myoe_agent.core.model.myoe_model import MYOEModel
from myoe_agent.core.model.ppo_bc import PPOBCModel
from myoe_agent.core.model.precision import resolve_autocast
from myoe_robot_interface.spec import RobotSpec

log = logging.getLogger(__name__)
Tensor = torch.Tensor
FLAG_COLUMNS = ("is_first", "is_last", "is_terminal", "is_expert")


def build_model(config: AgentConfig, spec: RobotSpec) -> torch.nn.Module:
    """The learner model of config.agent."""
    if config.is_bc:
        return BCModel(spec, config)
    if config.is_ppo:
        return (LAIfOModel if config.agent == "laifo" else PPOBCModel)(spec, config)
    return MYOEModel(spec, config)


class Agent:
    """MYOE (or a baseline of the same code) for one robot spec, on one device."""

    def __init__(self, config: AgentConfig, spec: RobotSpec, device: str = "cpu",
                 seed: int = 0) -> None:
        self.config, self.spec = config, spec
        self.device = torch.device(device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise ValueError("device 'cuda' was asked for but torch sees no CUDA device")
        # runtime.autocast resolved once for this device: "bf16" or "none", and why
        self.autocast, self.autocast_reason = resolve_autocast(config.runtime.autocast,
                                                               self.device)
        low, high = np.asarray(spec.action_low, np.float32), np.asarray(spec.action_high,
                                                                        np.float32)
        if not (high > low).all():
            raise ValueError(f"action bounds need low < high, got {low} and {high}")
        self._mid = torch.as_tensor((high + low) / 2, device=self.device)
        self._half = torch.as_tensor((high - low) / 2, device=self.device)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            model = build_model(config, spec)
        self.model = model.to(self.device)
        self._named = [(n, p) for n, p in self.model.named_parameters() if p.requires_grad]
        o = config.optim
        self.optimizer = torch.optim.Adam([p for _, p in self._named], lr=o.lr, eps=o.eps,
                                          weight_decay=o.weight_decay, foreach=True)
        self._train_gen = torch.Generator(self.device).manual_seed(2 * seed + 1)
        self._act_gen = torch.Generator(self.device).manual_seed(2 * seed + 2)
        self._step = 0
        self.skipped_updates = 0
        self.config_hash = config_hash(config)
        self._acting_names = self._acting_keys()

    # --- sizes and counters ------------------------------------------------------------------

    @property
    def step(self) -> int:
        """train() calls done (each one update on a main batch, plus one on a positive batch
        when given); skipped non-finite updates count too."""
        return self._step

    @property
    def batch_size(self) -> int:
        return self.config.runtime.batch_size

    @property
    def sequence_length(self) -> int:
        return self.config.runtime.sequence_length

    def batch_keys(self) -> tuple[str, ...]:
        """The columns train() reads from each batch."""
        return tuple(self.model.obs_keys) + ("action", "reward") + FLAG_COLUMNS + ("rho",)

    def parameter_counts(self) -> dict[str, int]:
        counts = {name: sum(p.numel() for p in mod.parameters())
                  for name, mod in self.model.parameter_groups().items()}
        counts["total"] = sum(p.numel() for _, p in self._named)
        counts["acting"] = sum(v.numel() for k, v in self.model.state_dict().items()
                               if k in self._acting_names)
        return counts

    # --- acting ------------------------------------------------------------------------------

    def initial_state(self, batch_size: int) -> dict[str, Tensor]:
        return self.model.initial_state(batch_size, self.device)

    def act(self, obs: Mapping[str, np.ndarray], state: dict[str, Tensor] | None = None,
            mode: str | Sequence[str] = "train") -> tuple[np.ndarray, dict[str, Tensor]]:
        """Action [B, action_dim] (float32, within the spec's bounds) for observations with a
        leading batch dim; train mode samples, eval mode takes the policy's mode. `mode` is one
        for the batch, or one per row (a batch of environments, some evaluating): still one
        forward pass (core.model.explore)."""
        action, _, state = self.act_drawn(obs, state, mode)
        return action, state

    def act_drawn(self, obs: Mapping[str, np.ndarray], state: dict[str, Tensor] | None = None,
                  mode: str | Sequence[str] = "train"
                  ) -> tuple[np.ndarray, np.ndarray, dict[str, Tensor]]:
        """act(), and the action as the policy drew it before it was clipped to the spec's
        bounds (a sample of the policy's Normal can fall outside them; equal to the action
        wherever it does not): the one an episode stores, so that a clone of the agent's own
        steps fits the policy's mean without the clip's pull towards the middle."""
        explore = from_modes(mode if isinstance(mode, str) else tuple(mode), self.device)
        tensors, batch = self._obs_tensors(obs, state is None)
        if not isinstance(mode, str) and len(mode) != batch:
            raise ValueError(f"{len(mode)} modes for a batch of {batch}")
        if state is None:
            state = self.initial_state(batch)
        if self.model.training:  # a recursive mode switch costs ~1 ms: only when needed
            self.model.eval()
        with torch.no_grad(), self._autocast(self.config.runtime.act_autocast):
            drawn, state = self.model.act(tensors, state, explore, self._act_gen)
        drawn = drawn.float()  # both scaled at once: one copy off the device per step
        both = self._mid + self._half * torch.stack((drawn.clamp(-1.0, 1.0), drawn))
        action, drawn = both.cpu().numpy().astype(np.float32)
        return action, drawn, state

    def _obs_tensors(self, obs: Mapping[str, np.ndarray],
                     first_default: bool) -> tuple[dict[str, Tensor], int]:
        shapes = self.spec.observation_shapes()
        out: dict[str, Tensor] = {}
        batch = None
        for key in self.model.obs_keys:
            if key not in obs:
                raise ValueError(f"observation lacks {key!r} (needs {list(self.model.obs_keys)})")
            value = np.asarray(obs[key])
            if value.shape[1:] != shapes[key] or (batch is not None and len(value) != batch):
                raise ValueError(f"observation {key!r} has shape {value.shape}, expected "
                                 f"[B, {', '.join(map(str, shapes[key]))}]")
            batch = len(value)
            out[key] = self._to_device(value, key)
        first = np.asarray(obs.get("is_first", np.full(batch, first_default)), bool)
        if first.shape != (batch,):
            raise ValueError(f"is_first has shape {first.shape}, expected ({batch},)")
        out["is_first"] = torch.from_numpy(first).to(self.device)
        return out, batch

    def _to_device(self, value: np.ndarray, key: str) -> Tensor:
        if key.startswith("image/"):
            if value.dtype != np.uint8:
                raise ValueError(f"{key!r} must be uint8, got {value.dtype}")
            return torch.from_numpy(np.ascontiguousarray(value)).to(self.device)
        return torch.from_numpy(np.asarray(value, np.float32)).to(self.device)

    # --- training ----------------------------------------------------------------------------

    def train(self, batch: Mapping[str, np.ndarray],
              positive: Mapping[str, np.ndarray] | None = None) -> dict[str, float]:
        """One update on `batch`, and one more on `positive` (metrics prefixed "positive/"),
        or, with runtime.positive_update "joint", one update on both stacked."""
        return self._train(batch, positive, False)

    def pretrain(self, demos: Mapping[str, np.ndarray]) -> dict[str, float]:
        """One update on a demo-only batch before any episode of the agent's own (the demo
        bootstrap, runtime.pretrain_updates): MYOE and Drm-BC train the world model and the
        expert term, no imagination; the BC and PPO baselines their usual losses. Counts as a
        step like train()."""
        return self._train(demos, None, True)

    def _train(self, batch: Mapping[str, np.ndarray], positive: Mapping[str, np.ndarray] | None,
               pretrain: bool) -> dict[str, float]:
        if positive is not None and self.config.runtime.positive_update == "joint":
            keys = self.batch_keys()
            _check_same_length(batch, positive)
            metrics = self._update({k: np.concatenate([np.asarray(batch[k]),
                                                       np.asarray(positive[k])]) for k in keys})
        else:
            metrics = self._update(batch, pretrain)
            if positive is not None:
                metrics.update({f"positive/{k}": v for k, v in self._update(positive).items()})
        self._step += 1
        return metrics

    def _update(self, batch: Mapping[str, np.ndarray], pretrain: bool = False) -> dict[str, float]:
        tensors = self.batch_tensors(batch)
        if not self.model.training:
            self.model.train()
        with self._autocast(True):
            losses, metrics = self.model.losses(tensors, self._train_gen, pretrain=pretrain)
        scales = self.model.loss_scales()
        if set(losses) != set(scales):
            raise RuntimeError(f"losses {sorted(losses)} do not match scales {sorted(scales)}")
        if "policy" in scales:
            scales = dict(scales, policy=scales["policy"] * self.policy_ramp())
        total = sum(scales[k] * losses[k].float() for k in losses)
        self.optimizer.zero_grad(set_to_none=True)
        grad_norm = torch.full((), float("nan"))
        finite = bool(torch.isfinite(total))
        if finite:
            total.backward()
            grad_norm = self._clip_gradients()
            finite = bool(torch.isfinite(grad_norm))
        if finite:
            for group in self.optimizer.param_groups:
                group["lr"] = self._learning_rate()
            self.optimizer.step()
        else:
            self.optimizer.zero_grad(set_to_none=True)
            self.skipped_updates += 1
            log.warning("update %d skipped: non-finite loss or gradient (total loss %s)",
                        self._step, float(total.detach()))
        self.model.after_update(finite)
        metrics.update({f"loss/{k}": v for k, v in losses.items()})
        metrics.update({"loss/total": total, "grad_norm": grad_norm})
        values = torch.stack([torch.as_tensor(v, dtype=torch.float32).detach().cpu()
                              for v in metrics.values()]).tolist()
        out = dict(zip(metrics, values))
        out.update(skipped=float(not finite), lr=self._learning_rate(),
                   policy_ramp=self.policy_ramp())
        return out

    def policy_ramp(self) -> float:
        """The factor on the RL policy term at this step: 0 through pretraining, then linear to
        1 over runtime.policy_warmup updates."""
        r = self.config.runtime
        if not r.policy_warmup:
            return 1.0
        return min(1.0, max(0.0, (self._step - r.pretrain_updates + 1) / r.policy_warmup))

    def _learning_rate(self) -> float:
        o = self.config.optim
        return o.lr * min(1.0, (self._step + 1) / o.warmup) if o.warmup else o.lr

    def _clip_gradients(self) -> Tensor:
        """Global grad norm (before clipping); clips per tensor (AGC) or globally."""
        params = [p for _, p in self._named if p.grad is not None]
        grads = [p.grad for p in params]
        norms = torch.stack(torch._foreach_norm(grads))
        total = torch.linalg.vector_norm(norms)
        o = self.config.optim
        if o.clip == "agc":
            pnorms = torch.stack(torch._foreach_norm(params))
            factors = torch.clamp(o.clip_value * pnorms.clamp(min=1e-3) / (norms + 1e-6), max=1.0)
            torch._foreach_mul_(grads, list(factors.unbind()))
        elif o.clip == "norm":
            torch._foreach_mul_(grads, torch.clamp(o.clip_value / (total + 1e-6), max=1.0))
        return total

    def batch_tensors(self, batch: Mapping[str, np.ndarray]) -> dict[str, Tensor]:
        missing = [k for k in self.batch_keys() if k not in batch]
        if missing:
            hint = " (label episodes first: core.data.labels)" if set(missing) & set(LABEL_KEYS) \
                else ""
            raise ValueError(f"batch lacks columns {missing}{hint}")
        lead = np.asarray(batch["action"]).shape[:2]
        shapes = dict(self.spec.observation_shapes(), action=(self.spec.action_dim,))
        out: dict[str, Tensor] = {}
        for key in self.batch_keys():
            value = np.asarray(batch[key])
            row = shapes.get(key, ())
            if value.shape != lead + row:
                raise ValueError(f"batch column {key!r} has shape {value.shape}, expected "
                                 f"{lead + row} ([B, T, ...])")
            if key in FLAG_COLUMNS:
                out[key] = torch.from_numpy(value.astype(bool)).to(self.device)
            else:
                out[key] = self._to_device(value, key)
        # the episode's actions as drawn (core.runtime.agent act_drawn); every model sees them
        # clipped to [-1, 1] as the robot received them, the expert term may read them as drawn
        out["action_drawn"] = (out["action"] - self._mid) / self._half
        out["action"] = out["action_drawn"].clamp(-1.0, 1.0)
        # rows past the end of a short episode are padding (replay sampler's `valid` column);
        # every loss averages over real rows only
        valid = batch.get("valid")
        if valid is None:
            out["valid"] = torch.ones(lead, dtype=torch.bool, device=self.device)
        else:
            valid = np.asarray(valid)
            if valid.shape != lead:
                raise ValueError(f"batch column 'valid' has shape {valid.shape}, expected "
                                 f"{lead} ([B, T])")
            out["valid"] = torch.from_numpy(valid.astype(bool)).to(self.device)
        return out

    def _autocast(self, enabled: bool):
        if not enabled or self.autocast != "bf16":
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    # --- weights and checkpoints -------------------------------------------------------------

    def _acting_keys(self) -> list[str]:
        prefixes = self.model.acting_prefixes()
        return [k for k in self.model.state_dict() if k.startswith(prefixes)]

    def acting_weights(self) -> dict[str, Tensor]:
        """CPU copies of exactly what act() needs, under stable names."""
        state = self.model.state_dict()
        return {k: state[k].detach().to("cpu").clone() for k in self._acting_names}

    def load_acting_weights(self, tensors: Mapping[str, Tensor]) -> None:
        """Swap in acting weights; checks names, shapes and dtypes first and raises ValueError
        naming the first mismatch, leaving the current weights untouched."""
        state = self.model.state_dict()
        expected = set(self._acting_names)
        missing, extra = sorted(expected - set(tensors)), sorted(set(tensors) - expected)
        if missing or extra:
            raise ValueError(f"acting weights do not fit this agent: missing {missing[:5]}, "
                             f"unexpected {extra[:5]}")
        for name in self._acting_names:
            got, own = tensors[name], state[name]
            if tuple(got.shape) != tuple(own.shape) or got.dtype != own.dtype:
                raise ValueError(f"acting weight {name!r} is {got.dtype} {tuple(got.shape)}, "
                                 f"this agent has {own.dtype} {tuple(own.shape)}")
        with torch.no_grad():
            for name in self._acting_names:
                state[name].copy_(tensors[name])

    def save_checkpoint(self, path: str | os.PathLike) -> None:
        """Model, optimiser, generators, counters, config and spec in one safetensors file."""
        tensors = {f"model/{k}": v for k, v in self.model.state_dict().items()}
        tensors.update(ckpt.optimizer_tensors(self.optimizer, [n for n, _ in self._named]))
        tensors["rng/train"] = self._train_gen.get_state()
        tensors["rng/act"] = self._act_gen.get_state()
        meta = {"config": self.config.to_dict(), "spec": self.spec.to_dict(),
                "step": self._step, "skipped_updates": self.skipped_updates,
                "config_hash": self.config_hash, "torch": torch.__version__}
        ckpt.write(path, tensors, meta)

    @classmethod
    def load_checkpoint(cls, path: str | os.PathLike, spec: RobotSpec, device: str = "cpu",
                        config: AgentConfig | None = None) -> Agent:
        """An agent resumed from `path`; refuses a checkpoint of another spec (or of another
        config than `config`, when given) with a ValueError that says what differs."""
        tensors, meta = ckpt.read(path)
        saved_spec = RobotSpec.from_dict(meta["spec"])
        if saved_spec != spec:
            diff = _differences(saved_spec.to_dict(), spec.to_dict())
            raise ckpt.CheckpointError(f"{path}: checkpoint is for another robot spec "
                                       f"(differs in {diff})")
        saved = AgentConfig.from_dict(meta["config"])
        if config is not None and config_hash(config) != config_hash(saved):
            diff = _differences(saved.to_dict(), config.to_dict())
            raise ckpt.CheckpointError(f"{path}: checkpoint has another agent config "
                                       f"(differs in {diff})")
        agent = cls(saved, spec, device)
        agent._restore(tensors, meta)
        return agent

    def _restore(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        model = {k[len("model/"):]: v for k, v in tensors.items() if k.startswith("model/")}
        try:
            self.model.load_state_dict(model, strict=True)
        except RuntimeError as err:
            raise ckpt.CheckpointError(f"checkpoint weights do not fit: {err}") from None
        ckpt.load_optimizer(self.optimizer, [n for n, _ in self._named], tensors)
        self._train_gen.set_state(tensors["rng/train"])
        self._act_gen.set_state(tensors["rng/act"])
        self._step = int(meta["step"])
        self.skipped_updates = int(meta["skipped_updates"])


def _check_same_length(batch: Mapping[str, np.ndarray],
                       positive: Mapping[str, np.ndarray]) -> None:
    a, b = np.asarray(batch["action"]).shape[1:2], np.asarray(positive["action"]).shape[1:2]
    if a != b:
        raise ValueError(f"main and positive batches need one sequence length to be stacked, "
                         f"got {a[0] if a else '?'} and {b[0] if b else '?'}")


def _differences(a: Mapping[str, Any], b: Mapping[str, Any], where: str = "") -> list[str]:
    out = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, Mapping) and isinstance(y, Mapping):
            out += _differences(x, y, f"{where}{key}.")
        elif x != y:
            out.append(f"{where}{key}: {x!r} vs {y!r}")
    return out[:5]
