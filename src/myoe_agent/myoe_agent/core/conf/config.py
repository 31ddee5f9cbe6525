"""Agent configuration: one frozen dataclass per component, and how overlays become a config.
The presets, recipes and agents are small overlays kept in `core/conf/presets.py`; what a valid
config is, in `core/conf/config_checks.py`. `load_config(preset, agent, overrides, recipe)` starts
from the dataclass defaults, applies the preset's overlay (model sizes, batch, rates), then the
recipe's (how the agent starts from its demos), then the agent's overlay (which parts of the
method are on), then the caller's overrides (nested dicts or dotted keys: {"ssm.deter": 128}).
The dataclass defaults follow the paper where it gives a number and the reference implementation
(NACLab's JAX code, itself built on DreamerV3) where the paper is silent; options name their
source in a comment. The recipe "paper" keeps them; "bootstrap" is the measured demo bootstrap,
and "selfimit", the default, that bootstrap with the expert term also cloning the agent's own
successful episodes (presets.RECIPES).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from typing import Any

from myoe_agent.core.conf.config_checks import validate
from myoe_agent.core.conf.presets import AGENTS, DEFAULT_RECIPE, PRESETS, RECIPES


@dataclasses.dataclass(frozen=True)
class EncoderConfig:
    """Observation encoder: an MLP over the state (and goal) vector, a CNN over the images."""

    mlp_units: int = 256
    mlp_layers: int = 2
    cnn_depth: int = 32
    cnn_mults: tuple[int, ...] = (1, 2, 4, 8)  # one stride-2 conv per entry: 64 px -> 4 px
    cnn_kernel: int = 4
    symlog: bool = True  # squash vector inputs (DreamerV3)
    include_goal: bool = True  # the goal vector is also an observation of the world model
    norm: str = "layer"
    act: str = "silu"


@dataclasses.dataclass(frozen=True)
class QueryConfig:
    """The goal / query g^theta (paper eq. 2, 5): learnable vector plus optional goal encoders."""

    learnable_dim: int = 32  # the learnable goal vector; 0 turns it off
    goal_vector: bool = True  # encode the goal vector when the robot has one
    goal_image_keys: tuple[str, ...] = ()  # e.g. ("image/goal",): images that show the goal
    units: int = 64
    layers: int = 1
    cnn_depth: int = 16


@dataclasses.dataclass(frozen=True)
class SSMConfig:
    """The QMoP-SSM (paper eq. 2-6)."""

    deter: int = 256  # GRU state h
    hidden: int = 256
    blocks: int = 1  # block-diagonal GRU (DreamerV3 / reference use 8 at large sizes)
    # "dreamer": normalised (block) GRU stepped in Python; "torch_gru": torch's fused GRU, one
    # native call per sequence when the posterior is "absolute" (fast on CPU)
    core: str = "dreamer"
    # "filter": the paper's q(s_t | o_t, h_t); "absolute": q(s_t | o_t), DreamerV3's and the
    # reference's `absolute` option, which takes the posterior out of the recurrence
    posterior: str = "filter"
    latent: str = "discrete"  # "discrete" (one-hot categoricals) or "gaussian"
    stoch: int = 16  # discrete: number of categoricals; gaussian: latent size
    classes: int = 16
    unimix: float = 0.01
    min_std: float = 0.1  # gaussian latents
    preference: bool = True  # the preference branch (off: plain RSSM, the Drm-BC baseline)
    # "shared": the paper's p(s^p_t | s^p_{t-1}, g, h_{t-1}) on the shared GRU state h;
    # "separate": the reference's own preference GRU state driven by the query embedding.
    preference_core: str = "shared"
    mixture: int = 2  # M preference priors (reference config: 2)
    posterior_query: bool = False  # reference: preference posterior also sees the query
    norm: str = "layer"
    act: str = "silu"


@dataclasses.dataclass(frozen=True)
class HeadsConfig:
    """Decoder, reward, continue, value and policy heads."""

    units: int = 256
    layers: int = 2
    decoder_units: int = 256
    decoder_layers: int = 2
    decode_images: bool = True
    # the reward head (eq. 4d) and the critic (eq. 12): "mse" (the paper's squared errors),
    # reward also "symlog_mse"; "twohot", the reference's (DreamerV3's) categorical over
    # symlog-spaced bins with two-hot targets (core/model/twohot.py), which fits returns of a few
    # hundred in the updates a run has
    reward_loss: str = "mse"
    value_loss: str = "mse"
    twohot_bins: int = 255  # reference: 255 bins over [-20, 20] in symlog space
    twohot_limit: float = 20.0
    # what the policy reads: "latent", [h, s^o, s^p] (paper eq. 8); "latent_obs", that plus
    # the (symlog) vector observation: the observed one where there is one (acting, replayed
    # rows), the decoder's stop-gradient reconstruction from [h, s^o] in imagined states
    # (the reconstruction everywhere cloned no better than "latent": docs/results.md); "obs",
    # the observation (or its reconstruction) alone, so the policy cannot key on the recurrent
    # state (our reading of why it clones handle-pull where latent_obs does not: not measured
    # apart); "obs_pref" (beyond the paper: eq. 8's s^p for the obs-reading policy), the
    # observation plus the preference state s^p, so the preference reaches the policy without
    # the recurrent state h. A robot with cameras only acts on the latent
    policy_input: str = "latent"
    policy_min_std: float = 0.1
    policy_max_std: float = 1.0
    norm: str = "layer"
    act: str = "silu"


@dataclasses.dataclass(frozen=True)
class WorldModelLossConfig:
    """Free-energy loss (paper eq. 4a-4f) and the mixture objective (eq. 6), with scales."""

    rec: float = 1.0
    rew: float = 1.0
    con: float = 1.0
    dyn: float = 1.0  # DreamerV3 dyn/rep split of eq. 4c (reference scales)
    rep: float = 0.1
    prefdyn: float = 1.0  # eq. 4e, same split
    prefrep: float = 0.1
    dist: float = 1.0  # eq. 4f
    mixture: float = 0.1  # eq. 6
    free_nats: float = 1.0
    distance: str = "neg_cosine"  # eq. 4f's D: "mse", "neg_cosine" or "l1"
    # "paper": m_t * D[q(s^p) || sg q(s^o)];  "reference": -rho * (cos(post) + cos(prior))
    distance_form: str = "paper"
    mixture_alpha: float = 0.1  # eq. 6 alpha
    # "sample": the paper's alpha * ||s_bar||_2;  "logits": the reference's alpha * sum(logits^2)
    mixture_l2: str = "sample"


@dataclasses.dataclass(frozen=True)
class BehaviourConfig:
    """Imagination, preference-regret reward, returns and actor-critic (paper eq. 7-13)."""

    horizon: int = 15
    imag_starts: int = 0  # replayed states to imagine from; 0: all B*T
    discount: float = 0.997  # 1 - 1/333 (reference discount horizon 333)
    lam: float = 0.95
    reward_scale: float = 1.0  # eq. 9: r^o
    regret_scale: float = 1.0  # eq. 9: (r^p - r^o); paper 1.0, reference 0.5
    # what the regret term measures (core/model/preference_regret.py): "reward", the paper's eq. 9,
    # r^p - r^o from the shared reward head on the imagined preference and representation
    # states; "latent" (beyond the paper, our form): the distance D(s^p, s^o) between the
    # imagined preference and representation states (wm_loss.distance's D, as eq. 4f pulls
    # q(s^p) toward q(s^o) on successful steps), which depends on the actions through s^o
    # whichever preference core runs
    regret_form: str = "reward"
    # beyond the paper: divide the regret term by its running std and multiply it by r^o's,
    # so it is neither lost in r^o nor swamps it whatever the reward head's scale (EMA 0.99)
    regret_norm: bool = False
    state_entropy_scale: float = 3e-4  # eq. 9: alpha H[p(s^o)]
    actor_entropy: float = 3e-4  # eq. 13b alpha
    expert_scale: float = 0.5  # eq. 13c beta
    expert_mask: str = "expert"  # "expert" (paper: is_expert) or "positive" (expert or rho > 0)
    expert_sample: bool = True  # eq. 13c compares a sample a ~ pi (paper) or the policy mean
    # eq. 13c's distance: "mse" (paper: ||a - a*||^2), "nll" (-log pi(a* | s), as MBC's), or
    # "mse_std" (mse for the mean, the std fitted by likelihood around the stopped mean)
    expert_loss: str = "mse"
    # beyond the paper: on the agent's own rows (expert_mask: positive) the mse compares the
    # action as the agent emits it, clipped to its range (a sample clipped, or for the mean
    # E[clip(a)] under the policy with its std stopped), so that cloning its own clipped
    # actions does not pull its mean towards 0: with std s, clipped samples of a mean 1 average
    # 1 - 0.4 s (0.64 at the initial std), and a mean fitted to them shrinks with every
    # generation. Demo rows (noise-free expert actions) keep the plain mse.
    expert_clip: bool = False
    # beyond the paper: on the agent's own rows the expert term's target is the action as the
    # policy drew it, before the agent clipped it to its range (episodes store it so; Agent
    # act_drawn). A mean fitted to draws of N(m, s) is m whatever s was, where one fitted to
    # their clipped values shrinks towards 0, and expert_clip's E[clip(a)] undoes that only
    # while the policy's std is the one the steps were drawn with (it narrows as it learns).
    # The world model and every other term still see the clipped action. Not with expert_clip.
    expert_drawn: bool = False
    # eq. 13c's average: "batch" (paper and reference: the mean over every row, so the term's
    # weight is beta x the batch's expert fraction) or "mask" (over the masked rows, as MBC)
    expert_norm: str = "batch"
    slow_value_reg: float = 1.0  # eq. 12 alpha (paper gives no value; reference 1.0)
    slow_value_rate: float = 0.02  # EMA rate of the target value network
    slow_target: bool = False  # bootstrap TD with V' (reference) instead of V (paper eq. 10)
    # the reference's replay value loss ("repval", scale 0.3; the paper has none): the critic
    # also fits lambda-returns of the real rewards along the replayed posterior sequence,
    # bootstrapped from the imagination's returns (actor_critic.replay_value_loss). 0: off
    repval_scale: float = 0.0
    repval_grad_to_model: bool = False  # DreamerV3's repval_grad: the term also trains the WM
    return_norm: bool = True  # DreamerV3 percentile scaling of advantages (reference)
    policy_scale: float = 1.0
    value_scale: float = 1.0
    bc_grad_to_model: bool = True  # reference: the expert term also trains the world model


@dataclasses.dataclass(frozen=True)
class BCConfig:
    """The MBC baselines: behaviour cloning on expert and the agent's own successful steps."""

    kind: str = "mlp"  # "mlp" (MBC), "rnn" (MBC-RNN), "vae" (MBC-VAE)
    units: int = 256
    layers: int = 2
    latent: int = 8  # MBC-VAE action latent
    kl_scale: float = 0.5
    positive_only_expert: bool = False  # True: clone expert steps only


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """The model-free baselines PPO-BC and LAIfO (core/model: ppo_bc.py, laifo.py): MLP policy
    and value over the encoded observation, PPO's clipped surrogate with GAE-lambda (discount
    and lambda from `behaviour`) on the replayed sequences. The paper gives no numbers."""

    units: int = 256  # policy and value MLPs (presets size them to MYOE's parameter count)
    layers: int = 2
    clip: float = 0.2  # PPO epsilon (Schulman et al. 2017)
    dual_clip: float = 3.0  # bound c A for negative advantages (Ye et al. 2020); 0: off
    snapshot_every: int = 8  # applied updates between refreshes of the proximal policy pi_old
    entropy: float = 3e-4  # as MYOE's actor entropy (eq. 13b alpha)
    value_scale: float = 1.0
    advantage_norm: bool = True  # per-batch mean/std advantage normalisation (PPO's usual)
    bc_scale: float = 0.5  # -log pi(a* | o) on expert rows; as MYOE's expert beta (eq. 13c)
    rl_on_expert: bool = True  # expert rows also enter the PPO and value terms


@dataclasses.dataclass(frozen=True)
class AILConfig:
    """LAIfO's discriminator D(x_t, x_{t+1}) of expert vs agent transitions (model/laifo.py)."""

    units: int = 256
    layers: int = 2
    # "vector": symlog of the state (and goal) vectors; "latent": the critic encoder's detached
    # embedding (LAIfO's latent, works with cameras); "auto": vector when the robot has one
    disc_input: str = "auto"
    grad_penalty: float = 10.0  # (||grad D|| - 1)^2 on interpolations (WGAN-GP; LAIfO uses 10)
    disc_scale: float = 1.0
    reward_scale: float = 1.0  # r = reward_scale * -log(1 - D) + task_reward * r_env
    task_reward: float = 1.0  # 0: pure imitation from observation


@dataclasses.dataclass(frozen=True)
class OptimConfig:
    lr: float = 3e-4
    eps: float = 1e-6
    clip: str = "agc"  # "agc" (adaptive gradient clipping, reference 0.3) or "norm"
    clip_value: float = 0.3
    warmup: int = 0
    weight_decay: float = 0.0


@dataclasses.dataclass(frozen=True)
class RuntimeConfig:
    batch_size: int = 16
    sequence_length: int = 64
    train_ratio: float = 32.0  # replayed steps per environment step (reference 32)
    positive_batches: bool = True  # also sample a batch of the positive table (train loop)
    # "separate": one update on the main batch, then one on the positive batch (reference);
    # "joint": one update on both batches stacked (half the optimiser steps, ~1.8x faster)
    positive_update: str = "separate"
    # "auto": bf16 where the device runs it natively (a CPU with AMX or AVX512-BF16, a GPU
    # with bf16), else fp32: on a CPU without them torch emulates bf16 and the cpu preset's
    # update is several times slower (core.model.precision); "bf16" or "none" (fp32) as set.
    # The config hash sees "auto", not what it resolves to on this machine.
    autocast: str = "auto"
    act_autocast: bool = False  # acting is faster in fp32 at batch 1
    # Demo bootstrap (beyond the paper; MoDem's recipe): updates on demo-only batches (world
    # model and policy BC, no imagination) before the first weights are published, and the
    # fraction of each main batch's sequences drawn from the demonstrations. 0 and 0: paper.
    pretrain_updates: int = 0
    demo_fraction: float = 0.0
    # updates after pretraining over which the reinforcement-learning policy term (MYOE's eq.
    # 13a, PPO's surrogate) ramps linearly from 0 to its scale, so the critic can catch up
    # with the pretrained policy (the main job's second eval round after pretraining fell from
    # 5/5 to 0/5). 200 helped the first 3,000 steps in-process on button-press and not later
    # (docs/results.md): off by default
    policy_warmup: int = 0
    channels_last: bool = True


@dataclasses.dataclass(frozen=True)
class AgentConfig:
    agent: str = "myoe"
    preset: str = "cpu"
    recipe: str = "paper"  # the overlay of RECIPES this config was built with
    encoder: EncoderConfig = EncoderConfig()
    query: QueryConfig = QueryConfig()
    ssm: SSMConfig = SSMConfig()
    heads: HeadsConfig = HeadsConfig()
    wm_loss: WorldModelLossConfig = WorldModelLossConfig()
    behaviour: BehaviourConfig = BehaviourConfig()
    bc: BCConfig = BCConfig()
    ppo: PPOConfig = PPOConfig()
    ail: AILConfig = AILConfig()
    optim: OptimConfig = OptimConfig()
    runtime: RuntimeConfig = RuntimeConfig()

    def __post_init__(self) -> None:
        validate(self)

    @property
    def is_bc(self) -> bool:
        return self.agent.startswith("mbc")

    @property
    def is_ppo(self) -> bool:
        """The model-free PPO baselines (PPO-BC, LAIfO)."""
        return self.agent in ("ppo_bc", "laifo")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AgentConfig:
        return _build(cls, data, "")


def config_hash(config: AgentConfig) -> str:
    """A stable short hash of every setting (same config, same hash, across processes)."""
    return hashlib.sha256(config.to_json().encode()).hexdigest()[:16]


def load_config(preset: str = "cpu", agent: str = "myoe",
                overrides: Mapping[str, Any] | None = None,
                recipe: str = DEFAULT_RECIPE) -> AgentConfig:
    """The config of `preset` for `agent` under `recipe`, with `overrides` (nested or dotted
    keys) on top."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; valid presets: {sorted(PRESETS)}")
    if agent not in AGENTS:
        raise ValueError(f"unknown agent {agent!r}; valid agents: {sorted(AGENTS)}")
    if recipe not in RECIPES:
        raise ValueError(f"unknown recipe {recipe!r}; valid recipes: {sorted(RECIPES)}")
    data: dict[str, Any] = {"agent": agent, "preset": preset, "recipe": recipe}
    for layer in (PRESETS[preset], RECIPES[recipe], AGENTS[agent], _nest(overrides or {})):
        _merge(data, layer)
    return AgentConfig.from_dict(data)


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in flat.items():
        parts = key.split(".")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"override {key!r} conflicts with another override")
        if isinstance(value, Mapping):
            _merge(node.setdefault(parts[-1], {}), _nest(value))
        else:
            node[parts[-1]] = value
    return out


def _merge(into: dict[str, Any], layer: Mapping[str, Any]) -> None:
    for key, value in layer.items():
        if isinstance(value, Mapping):
            node = into.setdefault(key, {})
            if not isinstance(node, dict):
                raise ValueError(f"config key {key!r} is not a section")
            _merge(node, value)
        else:
            into[key] = value


def _build(cls: type, data: Mapping[str, Any], where: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(f"unknown config keys {[where + k for k in unknown]}; "
                         f"valid keys in {where or 'the top level'}: {sorted(fields)}")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        default = fields[name].default
        if dataclasses.is_dataclass(default):
            if not isinstance(value, Mapping):
                raise ValueError(f"config section {where + name!r} needs a mapping")
            kwargs[name] = _build(type(default), value, f"{where}{name}.")
        else:
            kwargs[name] = _coerce(value, default, where + name)
    return cls(**kwargs)


def _coerce(value: Any, default: Any, name: str) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValueError(f"config {name!r} needs true/false, got {value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"config {name!r} needs a list, got {value!r}")
        return tuple(value)
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, type(default)) or isinstance(value, bool) != isinstance(default,
                                                                                   bool):
        raise ValueError(f"config {name!r} needs a {type(default).__name__}, got {value!r}")
    return value
