"""The PIG-Nav model: an early-fusion ViT over (observation, goal) with named output heads.

Early fusion (the paper): both images are patch-embedded by the same layer; every patch token gets
the positional embedding of its grid cell plus a learnable *image-type* embedding (0 = observation,
1 = goal); a learnable CLS token is prepended and one encoder attends over all 1 + 2N tokens.

Late fusion (the paper's ablation): each image goes through the encoder on its own (1 + N tokens, so
it never attends across images); the two CLS outputs are combined as [obs, goal, obs - goal].

Context (``config.context_frames`` = K > 0, ViNT / NoMaD style): the robot's own last K frames, each as its
difference from the observation, are stacked along the channels (3K), patch-embedded by their own layer
(`context_embed`) and added to the observation's patch tokens: the token count and the encoder's cost do not
change. A frame that has not changed (a blocked move) contributes nothing to that difference, so a second
path, `motion_embed`, carries how much each context frame differs: per frame, the mean absolute difference from
the observation and the mean absolute difference from a black frame (zero for a frame the robot does not have:
history before an episode's first step is black, `missing_frame`), through a small MLP whose output is added
to every observation token. With it "the last move was blocked" (a real frame, no change) is one easy feature,
distinct from "no history yet" (a black frame). Both layers' outputs start at zero, so a model given context
is, before training, exactly the model without it.
"""

from __future__ import annotations

import torch
from torch import nn

from ..config import PigNavConfig
from ..errors import InvalidInputError
from ..preprocess import black_frame_normalized
from .heads import DistanceHead, PoseHead, PoseSequenceHead
from .vit import Block, ConvStem, PatchEmbed

OBS, GOAL = 0, 1
MOTION_HIDDEN = 64  # hidden width of `motion_embed`


class PigNavModel(nn.Module):
    """Images in, normalised predictions out.

    forward(obs, goal): obs and goal are (B, 3, S, S) float tensors, already preprocessed
    (`pignav_sdk.preprocess`). Returns a dict with one entry per enabled head, in normalised units:
    ``waypoints`` (B, N, 4), ``relative_pose`` (B, 4), ``distance`` (B,), ``global_path`` (B, N, 4).
    """

    def __init__(self, config: PigNavConfig) -> None:
        super().__init__()
        self.config = config
        C = config.width
        self.patch_embed = PatchEmbed(config.patch_size, C)
        #: goal_embed="pair": the goal's tokens from the goal and observation stacked (`embed_goal`)
        self.pair_embed = ConvStem(config.patch_size, C, in_channels=6) if config.goal_embed == "pair" else None
        self.cls_token = nn.Parameter(torch.zeros(1, 1, C))
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + config.num_patches, C))  # [CLS] + grid
        self.type_embed = nn.Parameter(torch.zeros(2, C))  # (obs, goal)
        K = config.context_frames
        self.context_embed = PatchEmbed(config.patch_size, C, in_channels=3 * K) if K else None
        self.motion_embed = (
            nn.Sequential(nn.Linear(2 * K, MOTION_HIDDEN), nn.GELU(), nn.Linear(MOTION_HIDDEN, C)) if K else None
        )
        # a black frame as preprocessing leaves it: what a frame the robot does not have looks like
        black = black_frame_normalized(config.preprocess)
        self.register_buffer("missing_frame", black.view(1, 1, 3, 1, 1), persistent=False)
        self.blocks = nn.ModuleList(
            Block(C, config.num_heads, config.mlp_ratio, config.layer_scale) for _ in range(config.depth)
        )
        self.norm = nn.LayerNorm(C, eps=1e-6)
        feature_dim = C if config.fusion == "early" else 3 * C
        hidden, N = config.head_hidden, config.num_waypoints
        heads = {
            "waypoints": lambda: PoseSequenceHead(feature_dim, hidden, N),
            "relative_pose": lambda: PoseHead(feature_dim, hidden),
            "distance": lambda: DistanceHead(feature_dim, hidden),
            "global_path": lambda: PoseSequenceHead(feature_dim, hidden, N),
        }
        self.heads = nn.ModuleDict({name: heads[name]() for name in config.heads})
        #: The last block computes the CLS token alone (the heads read nothing else): the same function, about
        #: 7% less work for ViT-B, but float32 rounding differs in the last bits, which closed-loop
        #: episodes amplify. Off here, so float32 results stay those the committed benchmark JSONs were made
        #: with; the bf16 / int8 inference copies (`pignav_sdk.precision`) turn it on.
        self.cls_only_last_block = False
        #: Inference copies may replace the per-head loop by one module computing every head
        #: (`pignav_sdk.precision.FusedHeads`); None here.
        self.fused_heads: nn.Module | None = None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        for p in (self.cls_token, self.pos_embed, self.type_embed):
            nn.init.trunc_normal_(p, std=0.02)
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.trunc_normal_(m.weight, std=0.02)
                nn.init.zeros_(m.bias)
            elif isinstance(m, nn.LayerNorm):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)
        w = self.patch_embed.proj.weight
        nn.init.xavier_uniform_(w.view(w.shape[0], -1))
        nn.init.zeros_(self.patch_embed.proj.bias)
        if self.context_embed is not None:  # context starts switched off: the model is the one without it
            nn.init.zeros_(self.context_embed.proj.weight)
            nn.init.zeros_(self.context_embed.proj.bias)
            nn.init.normal_(self.motion_embed[0].weight, std=1.0)  # the features are O(1): spread the units
            nn.init.zeros_(self.motion_embed[2].weight)
            nn.init.zeros_(self.motion_embed[2].bias)

    # -- stages ---------------------------------------------------------------------------------

    def embed_patches(self, images: torch.Tensor, image_type: int) -> torch.Tensor:
        """(B, 3, S, S) -> (B, N, C) patch tokens with positional and image-type embeddings added."""
        return self.patch_embed(images) + self.pos_embed[:, 1:] + self.type_embed[image_type]

    def embed_observation(self, obs: torch.Tensor, context: torch.Tensor | None) -> torch.Tensor:
        """The observation's patch tokens, with its context's (if the model takes context) added."""
        tokens = self.embed_patches(obs, OBS)
        if self.context_embed is None:
            return tokens
        missing = self.missing_frame.to(obs.dtype)
        if context is None:  # no history (an episode's first step): every context frame is missing (black)
            context = missing.expand(obs.shape[0], self.config.context_frames, *obs.shape[1:])
        diff = context - obs.unsqueeze(1)  # (B, K, 3, S, S); zeros where nothing moved
        # per frame: how much it differs from the observation (0: no move), and from black (0: no such frame)
        motion = torch.cat([diff.abs().mean((2, 3, 4)), (context - missing).abs().mean((2, 3, 4))], 1)
        tokens = tokens + self.motion_embed(motion).to(tokens.dtype).unsqueeze(1)
        return tokens + self.context_embed(diff.flatten(1, 2))

    def embed_goal(self, goal: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """The goal's patch tokens: from the goal image alone, or (goal_embed="pair") from goal and observation."""
        if self.pair_embed is None:
            return self.embed_patches(goal, GOAL)
        return self.pair_embed(torch.cat([goal, obs], dim=1)) + self.pos_embed[:, 1:] + self.type_embed[GOAL]

    def encode(self, patch_tokens: torch.Tensor) -> torch.Tensor:
        """(B, T, C) patch tokens -> (B, C) normalised CLS output of the encoder."""
        cls = (self.cls_token + self.pos_embed[:, :1]).expand(patch_tokens.shape[0], -1, -1)
        x = torch.cat([cls, patch_tokens], dim=1)  # (B, 1 + T, C)
        last = len(self.blocks) - 1 if self.cls_only_last_block else -1
        for i, block in enumerate(self.blocks):
            x = block(x, first_only=i == last)  # only the CLS output is read
        return self.norm(x[:, 0])

    def forward_early(
        self, obs: torch.Tensor, goal: torch.Tensor, context: torch.Tensor | None = None
    ) -> torch.Tensor:
        """One encoder pass over [CLS, obs patches, goal patches]: (B, 1 + 2N, C) -> (B, C)."""
        tokens = torch.cat([self.embed_observation(obs, context), self.embed_goal(goal, obs)], dim=1)
        return self.encode(tokens)

    def forward_late(
        self, obs: torch.Tensor, goal: torch.Tensor, context: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Each image encoded on its own (stacked along the batch): -> (B, 3C) = [obs, goal, obs - goal]."""
        tokens = torch.cat([self.embed_observation(obs, context), self.embed_goal(goal, obs)], dim=0)
        cls_obs, cls_goal = self.encode(tokens).unflatten(0, (2, -1)).unbind(0)  # batch size stays symbolic (ONNX)
        return torch.cat([cls_obs, cls_goal, cls_obs - cls_goal], dim=-1)

    def forward_heads(self, feature: torch.Tensor) -> dict[str, torch.Tensor]:
        if self.fused_heads is not None:
            return self.fused_heads(feature)
        return {name: head(feature) for name, head in self.heads.items()}

    def forward(
        self, obs: torch.Tensor, goal: torch.Tensor, context: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        """`context`: (B, K, 3, S, S) preprocessed frames t-1 .. t-K for a model with ``context_frames`` = K
        (None: no history, every context frame missing, as black frames; see `missing_frame`); must be None
        otherwise."""
        S = self.config.image_size
        for name, x in (("obs", obs), ("goal", goal)):
            if x.ndim != 4 or tuple(x.shape[1:]) != (3, S, S):
                raise InvalidInputError(
                    f"{name}: PigNavModel takes preprocessed (B, 3, {S}, {S}) tensors, got {tuple(x.shape)}; "
                    "use pignav_sdk.preprocess.preprocess_images or Policy.step for raw images"
                )
        if obs.shape[0] != goal.shape[0]:
            raise InvalidInputError(f"obs and goal batch sizes differ: {obs.shape[0]} vs {goal.shape[0]}")
        K = self.config.context_frames
        if context is not None:
            if not K:
                raise InvalidInputError(
                    "context: this model takes no context frames (config.context_frames = 0); pass context=None"
                )
            if context.ndim != 5 or tuple(context.shape[1:]) != (K, 3, S, S) or context.shape[0] != obs.shape[0]:
                raise InvalidInputError(
                    f"context: PigNavModel takes preprocessed ({obs.shape[0]}, {K}, 3, {S}, {S}) tensors "
                    f"(frames t-1 .. t-{K}), got {tuple(context.shape)}"
                )
        if self.config.fusion == "early":
            feature = self.forward_early(obs, goal, context)
        else:
            feature = self.forward_late(obs, goal, context)
        return self.forward_heads(feature)

    # -- bookkeeping ------------------------------------------------------------------------------

    def encoder_state_keys(self) -> list[str]:
        """Names of the tensors a pretrained ViT provides (everything but type embedding and heads)."""
        own = ("heads.", "type_embed", "context_embed", "motion_embed", "pair_embed")
        return [k for k in self.state_dict() if not k.startswith(own)]

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def flops_per_step(self) -> int:
        """Analytic multiply-add count x 2 of one (obs, goal) forward pass, batch 1 (matmuls only), as
        computed: with `cls_only_last_block` the last block runs `qkv` on every token but attention,
        projection and MLP on CLS alone."""
        c, N, C = self.config, self.config.num_patches, self.config.width
        hidden = int(C * c.mlp_ratio)
        seqs = [(1 + 2 * N)] if c.fusion == "early" else [1 + N, 1 + N]
        flops = 2 * (2 + c.context_frames) * N * (3 * c.patch_size**2) * C  # patch embeddings
        if self.pair_embed is not None:  # the goal's through the stem instead (inference copies may wrap it)
            stem = getattr(self.pair_embed, "module", self.pair_embed)
            flops += stem.flops(c.image_size) - 2 * N * (3 * c.patch_size**2) * C

        def block(T: int, queries: int) -> int:
            return T * C * 3 * C + queries * (C * C + 2 * C * hidden + 2 * T * C)

        for T in seqs:
            last = block(T, 1) if self.cls_only_last_block else block(T, T)
            flops += 2 * ((c.depth - 1) * block(T, T) + last)
        return int(flops)
