"""The queryable mixture-of-preferences state space model, QMoP-SSM (paper eq. 2-6).

Symbols (shapes; N = flat batch, B x T = replayed sequences):
  h_t    deter  [N, D]   GRU state, h_t = f(h_{t-1}, s^o_{t-1}, a_{t-1})
  s^o_t  stoch  [N, F]   representation state: prior p(s^o_t | h_t), posterior q(s^o_t | h_t, e_t)
  s^p_t  pstoch [N, F]   preference state, prior driven by the goal query q instead of the action
  h^p_t  pdeter [N, D]   own preference GRU state (preference_core="separate", the reference)
  q      query  [N, Q]   encoded goal; mixture weights softmax(W q + b) over M components (eq. 5)

Preference prior, "shared" core (the paper): p(s^p_t | s^p_{t-1}, g, h_{t-1}) = MLP(h_{t-1},
s^p_{t-1}, q). "separate" core (the reference): h^p_t = f^p(h^p_{t-1}, s^p_{t-1}, q), prior
MLP(h^p_t, q). Both posteriors are M-component mixtures too, gated by the same softmax(W q + b);
raw distribution parameters are mixed linearly (paper eq. 5; reference: mixed logits).

Speed: per-step work is only what the recurrence needs. Projections of actions, embeddings and
queries are computed for the whole sequence ahead, and noise is drawn ahead (same generator).
"""

from __future__ import annotations

import torch
from torch import nn

from myoe_agent.core.conf.config import SSMConfig
from myoe_agent.core.model.distributions import LatentSpace, softmax
from myoe_agent.core.model.explore import Explore
from myoe_agent.core.model.explore import draw as draw_rows
from myoe_agent.core.model.networks import MLP, FusedGRU, GRUCore, SplitMLP

Tensor = torch.Tensor
State = dict[str, Tensor]


class MixtureHead(nn.Module):
    """M components of raw latent parameters from inputs [a, b], mixed by weights (eq. 5)."""

    def __init__(self, a: int, b: int, hidden: int, mixture: int, raw: int, norm: str,
                 act: str) -> None:
        super().__init__()
        self.mixture, self.raw = mixture, raw
        self.net = SplitMLP(a, b, hidden, mixture * raw, norm=norm, act=act)

    def pre(self, b: Tensor) -> Tensor:
        return self.net.pre(b)

    def step(self, a: Tensor, pre: Tensor, weights: Tensor) -> Tensor:
        comps = self.net.step(a, pre).unflatten(-1, (self.mixture, self.raw))  # [..., M, raw]
        return (weights.unsqueeze(-1).to(comps.dtype) * comps).sum(-2)

    def forward(self, a: Tensor, b: Tensor, weights: Tensor) -> Tensor:
        return self.step(a, self.pre(b), weights)


class QMoPSSM(nn.Module):
    """Representation and preference state space models on one GRU core (eq. 2)."""

    def __init__(self, cfg: SSMConfig, embed: int, query: int, action_dim: int) -> None:
        super().__init__()
        self.cfg = cfg
        self.latent = LatentSpace(cfg.latent, cfg.stoch, cfg.classes, cfg.unimix, cfg.min_std)
        self.preference = cfg.preference
        self.separate = cfg.preference and cfg.preference_core == "separate"
        feat, raw, d, hid = self.latent.feature_size, self.latent.raw_size, cfg.deter, cfg.hidden
        kw = dict(norm=cfg.norm, act=cfg.act)
        self.absolute = cfg.posterior == "absolute"
        post_a = 0 if self.absolute else d  # the posterior sees h_t unless "absolute"
        self.core = self._core(feat, action_dim)
        self.post = SplitMLP(post_a, embed, hid, raw, **kw)
        self.prior = MLP(d, hid, 1, raw, **kw)
        if cfg.preference:
            self.gate = nn.Linear(query, cfg.mixture)  # z = W q + b (eq. 5)
            post_b = embed + (query if cfg.posterior_query else 0)
            self.ppost = MixtureHead(post_a, post_b, hid, cfg.mixture, raw, **kw)
            if self.separate:
                self.pcore = self._core(feat, query)
                self.pprior = MixtureHead(d, query, hid, cfg.mixture, raw, **kw)
            else:
                self.pprior = MixtureHead(d + feat, query, hid, cfg.mixture, raw, **kw)
        self.acting_prefixes = ("core.", "post.", "gate.", "ppost.", "pcore.")

    def _core(self, stoch: int, cond: int) -> nn.Module:
        c = self.cfg
        if c.core == "torch_gru":
            return FusedGRU(c.deter, stoch, cond)
        return GRUCore(c.deter, stoch, cond, c.hidden, c.blocks, norm=c.norm, act=c.act)

    # --- sizes and features ------------------------------------------------------------------

    @property
    def rep_size(self) -> int:
        return self.cfg.deter + self.latent.feature_size

    @property
    def policy_size(self) -> int:
        size = self.rep_size
        if self.preference:
            size += self.latent.feature_size + (self.cfg.deter if self.separate else 0)
        return size

    @property
    def state_keys(self) -> tuple[str, ...]:
        keys = ("deter", "stoch") + (("pstoch",) if self.preference else ())
        return keys + (("pdeter",) if self.separate else ())

    def initial(self, batch: int, device: torch.device | str) -> State:
        sizes = {"deter": self.cfg.deter, "stoch": self.latent.feature_size,
                 "pstoch": self.latent.feature_size, "pdeter": self.cfg.deter}
        return {k: torch.zeros(batch, sizes[k], device=device) for k in self.state_keys}

    def rep_features(self, state: State) -> Tensor:
        """[h, s^o]: input of the decoder, reward, continue and value heads."""
        return torch.cat([state["deter"], state["stoch"]], -1)

    def pref_features(self, state: State) -> Tensor:
        """[h (or h^p), s^p]: the preference state, read by the shared reward head."""
        deter = state["pdeter"] if self.separate else state["deter"]
        return torch.cat([deter, state["pstoch"]], -1)

    def policy_features(self, state: State) -> Tensor:
        """pi(a | s^o, s^p, h) (eq. 8); reference: concat(deter, stoch, prefdeter, prefstoch)."""
        if not self.preference:
            return self.rep_features(state)
        parts = [state["deter"], state["stoch"]]
        if self.separate:
            parts.append(state["pdeter"])
        return torch.cat(parts + [state["pstoch"]], -1)

    def mixture_weights(self, query: Tensor) -> Tensor:
        """sigma(W q + b), the M mixture probabilities (eq. 5)."""
        return softmax(self.gate(query).float())

    def _ppost_b(self, embed: Tensor, query: Tensor) -> Tensor:
        return torch.cat([embed, query], -1) if self.cfg.posterior_query else embed

    # --- filtering ---------------------------------------------------------------------------

    def observe_step(self, state: State, action: Tensor, embed: Tensor, query: Tensor,
                     is_first: Tensor, generator: torch.Generator | None,
                     sample: Explore = True) -> State:
        """One filtering step for acting: the posterior state after observation t (sampled,
        or the posteriors' modes when `sample` is false: deterministic evaluation; a bool per
        row for a batch of environments in different modes, core.model.explore)."""
        def draw(raw: Tensor) -> Tensor:
            return draw_rows(sample, lambda: self._sample(raw, generator),
                             lambda: self._mode(raw))
        keep = (~is_first).to(action.dtype).unsqueeze(-1)
        state = {k: v * keep for k, v in state.items()}
        deter = self.core(state["deter"], state["stoch"], action * keep)
        new = {"deter": deter}
        new["stoch"] = draw(self.post(self._post_a(deter), embed))
        if self.preference:
            weights = self.mixture_weights(query)
            deter_p = deter
            if self.separate:
                deter_p = new["pdeter"] = self.pcore(state["pdeter"], state["pstoch"], query)
            ppost = self.ppost(self._post_a(deter_p), self._ppost_b(embed, query), weights)
            new["pstoch"] = draw(ppost)
        return new

    def _post_a(self, deter: Tensor) -> Tensor:
        """The posterior's recurrent input: h_t, or nothing for an absolute posterior."""
        return deter[..., :0] if self.absolute else deter

    def _sample(self, raw: Tensor, generator: torch.Generator | None) -> Tensor:
        return self.latent.flat(self.latent.dist(raw).sample(generator))

    def _mode(self, raw: Tensor) -> Tensor:
        return self.latent.flat(self.latent.dist(raw).mode())

    def observe(self, embed: Tensor, prev_action: Tensor, query: Tensor, is_first: Tensor,
                state: State, generator: torch.Generator | None) -> dict[str, Tensor]:
        """Filter replayed sequences [B, T, ...]; returns posterior states and the raw prior and
        posterior parameters of both models, all [B, T, ...]. Only the recurrence is a loop
        (with an absolute posterior, only the GRU: one native call with the fused core)."""
        keep = (~is_first).to(embed.dtype).unsqueeze(-1)
        if self.absolute:
            seq = self._observe_absolute(embed, prev_action, query, is_first, keep, state,
                                         generator)
        else:
            seq = self._observe_filter(embed, prev_action, query, is_first, keep, state,
                                       generator)
        seq["prior"] = self.prior(seq["deter"])
        if self.preference:
            self._preference_sequence(seq, embed, query, keep, state, generator)
        return seq

    def _observe_absolute(self, embed: Tensor, prev_action: Tensor, query: Tensor,
                          is_first: Tensor, keep: Tensor, state: State,
                          generator: torch.Generator | None) -> dict[str, Tensor]:
        lead = tuple(embed.shape[:2])
        seq = {"post": self.post(embed[..., :0], embed)}
        seq["stoch"] = self.latent.sample_with(seq["post"], self.latent.noise(lead, generator,
                                                                              embed))
        prev = _shifted(seq["stoch"], state["stoch"], keep)
        seq["deter"] = self.core.sequence(prev, prev_action * keep, state["deter"], is_first)
        if self.separate:
            weights = self.mixture_weights(query)
            seq["ppost"] = self.ppost(embed[..., :0], self._ppost_b(embed, query), weights)
            noise = self.latent.noise(lead, generator, embed)
            seq["pstoch"] = self.latent.sample_with(seq["ppost"], noise)
            prev = _shifted(seq["pstoch"], state["pstoch"], keep)
            seq["pdeter"] = self.pcore.sequence(prev, query, state["pdeter"], is_first)
        return seq

    def _observe_filter(self, embed: Tensor, prev_action: Tensor, query: Tensor,
                        is_first: Tensor, keep: Tensor, state: State,
                        generator: torch.Generator | None) -> dict[str, Tensor]:
        b, t_len = embed.shape[:2]
        resets = is_first.any(0).tolist()
        cond = self.core.project(prev_action * keep)
        post_pre = self.post.pre(embed)
        noise = self.latent.noise((b, t_len), generator, embed)
        if self.separate:
            weights = self.mixture_weights(query)
            pcond = self.pcore.project(query)
            ppost_pre = self.ppost.pre(self._ppost_b(embed, query))
            pnoise = self.latent.noise((b, t_len), generator, embed)
        steps: list[State] = []
        loop_keys = ("deter", "stoch") + (("pdeter", "pstoch") if self.separate else ())
        for t in range(t_len):
            if resets[t]:
                state = {k: state[k] * keep[:, t] for k in loop_keys}
            new = {"deter": self.core.step(state["deter"], state["stoch"], cond[:, t])}
            new["post"] = self.post.step(new["deter"], post_pre[:, t])
            new["stoch"] = self.latent.sample_with(new["post"], noise[:, t])
            if self.separate:
                new["pdeter"] = self.pcore.step(state["pdeter"], state["pstoch"], pcond[:, t])
                new["ppost"] = self.ppost.step(new["pdeter"], ppost_pre[:, t], weights[:, t])
                new["pstoch"] = self.latent.sample_with(new["ppost"], pnoise[:, t])
            steps.append(new)
            state = new
        return {k: torch.stack([s[k] for s in steps], 1) for k in steps[0]}

    def _preference_sequence(self, seq: dict[str, Tensor], embed: Tensor, query: Tensor,
                             keep: Tensor, state0: State,
                             generator: torch.Generator | None) -> None:
        """Batched preference posterior and prior over [B, T] (shared core), or the prior from
        the separate core's states."""
        weights = self.mixture_weights(query)
        if self.separate:
            seq["pprior"] = self.pprior(seq["pdeter"], query, weights)
            return
        seq["ppost"] = self.ppost(self._post_a(seq["deter"]), self._ppost_b(embed, query),
                                  weights)
        noise = self.latent.noise(tuple(embed.shape[:2]), generator, embed)
        seq["pstoch"] = self.latent.sample_with(seq["ppost"], noise)
        prev_deter = _shifted(seq["deter"], state0["deter"], keep)
        prev_pstoch = _shifted(seq["pstoch"], state0["pstoch"], keep)
        seq["pprior"] = self.pprior(torch.cat([prev_deter, prev_pstoch], -1), query, weights)

    def final_state(self, seq: dict[str, Tensor]) -> State:
        return {k: seq[k][:, -1] for k in self.state_keys}

    # --- imagination -------------------------------------------------------------------------

    def imagine_context(self, query: Tensor) -> dict[str, Tensor]:
        """What a fixed goal query contributes to every imagination step, computed once."""
        if not self.preference:
            return {}
        ctx = {"weights": self.mixture_weights(query), "pprior_pre": self.pprior.pre(query)}
        if self.separate:
            ctx["pcond"] = self.pcore.project(query)
        return ctx

    def imagine_step(self, state: State, action: Tensor, ctx: dict[str, Tensor],
                     noise: Tensor, pnoise: Tensor | None) -> tuple[State, dict[str, Tensor]]:
        """Roll the representation prior with the action and the preference prior with the
        goal (eq. 8); `noise`/`pnoise` are this step's pre-drawn latent noise."""
        deter = self.core(state["deter"], state["stoch"], action)
        prior = self.prior(deter)
        new = {"deter": deter, "stoch": self.latent.sample_with(prior, noise)}
        raws = {"prior": prior}
        if self.preference:
            if self.separate:
                new["pdeter"] = self.pcore.step(state["pdeter"], state["pstoch"], ctx["pcond"])
                inp = new["pdeter"]
            else:
                inp = torch.cat([state["deter"], state["pstoch"]], -1)
            raws["pprior"] = self.pprior.step(inp, ctx["pprior_pre"], ctx["weights"])
            new["pstoch"] = self.latent.sample_with(raws["pprior"], pnoise)
        return new, raws


def _shifted(seq: Tensor, first: Tensor, keep: Tensor) -> Tensor:
    """x_{t-1} for every t (`first` is the value before the sequence), zero at episode starts."""
    return torch.cat([first.unsqueeze(1).to(seq.dtype), seq[:, :-1]], 1) * keep.to(seq.dtype)
