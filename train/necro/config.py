"""Typed, named training configs. Each is validated on construction and saved, as JSON, in
every checkpoint and beside every ONNX file (`RunConfig.to_dict` / `from_dict`).

Names: `small-*` trains on the 2-core CPU; `paper-*` has the paper's sizes (DESIGN.md "Model":
OwO 8 blocks d=512; TAT 3 blocks of 2 conv + 2 transformer layers; RVQ 6 x 1024; AdamW,
cosine 2e-4 -> 2e-5, gradient clipping, 24k iterations).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

KINDS = ("owo", "nec", "zeropad", "evaluator", "generator")


@dataclass
class OwOConfig:
    dim: int = 64
    blocks: int = 3
    heads: int = 4
    edge_dim: int = 32
    offset_freqs: int = 6  # sinusoidal frequencies per offset component
    ffn_mult: int = 2
    # Pretext objectives (paper C.2), each switchable for the ablations.
    offset: bool = True  # adjacent (parent -> child) offset regression
    dist: bool = True  # any-pair rest-position offset regression
    lca: bool = True  # lowest common ancestor by dot-product attention over joints
    con: bool = True  # joint-name InfoNCE against the MiniLM name embeddings
    # The paper's lambda_geo (Offset and Dist.), lambda_lca and lambda_sem (Con.), eq. in C.2.
    geo_weight: float = 1.0
    lca_weight: float = 1.0
    con_weight: float = 1.0
    name_mask_prob: float = 0.15  # names hidden from node init, so Con. has work to do
    tau: float = 0.07
    pairs: int = 256  # joint pairs per skeleton and step for Dist. and LCA

    def __post_init__(self):
        if self.dim % self.heads:
            raise ValueError(f"owo.dim {self.dim} is not a multiple of owo.heads {self.heads}")
        if not 0.0 <= self.name_mask_prob < 1.0:
            raise ValueError(f"owo.name_mask_prob {self.name_mask_prob} is not in [0, 1)")


@dataclass
class QuantizerConfig:
    type: str = "rvq"  # rvq or vq
    depth: int = 6  # R codebooks (1 for vq)
    codebook_size: int = 512  # K
    ema_decay: float = 0.99  # EMA codebook updates (van den Oord et al. 2017, appendix)
    commitment: float = 0.02  # beta of the commitment loss
    reset_below: float = 0.1  # restart a code below this fraction of its uniform EMA usage
    # Quantize a training step with the codes looked up before that step's EMA update (VQ-VAE,
    # MoMask's QuantizeEMAReset). False: looked up again after it, so a code just restarted
    # on an input quantizes that input with no error in that step (the shipped models).
    lookup_before_update: bool = False

    def __post_init__(self):
        if self.type not in ("rvq", "vq"):
            raise ValueError(f"quantizer.type {self.type!r}: expected rvq or vq")
        if self.type == "vq" and self.depth != 1:
            raise ValueError(f"quantizer.type vq has depth 1, not {self.depth}")
        if not 0.0 <= self.reset_below < 1.0:
            raise ValueError(f"quantizer.reset_below {self.reset_below} is not in [0, 1)")
        if self.depth < 1 or self.codebook_size < 2:
            raise ValueError("quantizer.depth >= 1 and codebook_size >= 2")


@dataclass
class TATConfig:
    dim: int = 64
    blocks: int = 2
    conv_layers: int = 2  # ResNet1D layers per block
    transformer_layers: int = 1  # over joints, per block
    heads: int = 4
    strides: list[int] = field(default_factory=lambda: [2, 2])  # time downsampling per block
    window: int = 64  # training window, frames
    # Decoder: the code vector is added to every joint token at every (downsampled) frame,
    # as the encoder adds Proj(h_j) to each joint's MLP(Theta); without it only the virtual
    # joint carries the code and the joints read it through attention alone.
    codes_to_joints: bool = False
    # Encoder, the mirror of codes_to_joints: the virtual joint starts at every frame as
    # `pool_queries` attention-weighted sums of the joint tokens (full width each, not split
    # into heads), concatenated and projected to dim; 0 = a learned constant, as before.
    pool_queries: int = 0
    # The root (joint 0) gets its own input MLP in the encoder and its own output MLP in the
    # decoder: its row (displacement + global orientation, any heading) is unlike the local
    # rotations of the other joints, which share one MLP each way.
    root_head: bool = False
    # Decoder: FiLM conditioning on the target skeleton (Perez et al. 2018): before each
    # block's transformer layers every joint token becomes (1 + gamma(h_j)) * x + beta(h_j),
    # gamma and beta linear in the joint's OwO embedding (zero at initialization), instead
    # of the skeleton entering by the one additive term at the decoder's input alone.
    film: bool = False
    # Encoder: the virtual joint also gets sum_j W(h_j) MLP(Theta_tj) / J, W(h_j) a dim x dim
    # matrix linear in the joint's OwO embedding (zero at initialization), so that each
    # joint's features enter by what the joint is.
    virtual_sum: bool = False

    def __post_init__(self):
        if len(self.strides) != self.blocks:
            raise ValueError(
                f"tat.strides has {len(self.strides)} entries for {self.blocks} blocks"
            )
        if self.dim % self.heads:
            raise ValueError(f"tat.dim {self.dim} is not a multiple of tat.heads {self.heads}")
        if self.window % self.downsample:
            raise ValueError(f"tat.window {self.window} is not a multiple of {self.downsample}")
        if self.pool_queries < 0:
            raise ValueError(f"tat.pool_queries {self.pool_queries} is negative")

    @property
    def downsample(self) -> int:
        r = 1
        for s in self.strides:
            r *= s
        return r


@dataclass
class EvaluatorConfig:
    dim: int = 128  # shared embedding size
    hidden: int = 64
    transformer_layers: int = 2
    heads: int = 4
    window: int = 64
    tau: float = 0.07


@dataclass
class GeneratorConfig:
    """The text-to-motion generator over a tokenizer's codes (necro.generator)."""

    tokenizer: str = "models/nec-rvq6"  # the tokenizer folder whose codes it generates
    dim: int = 256
    layers: int = 4
    heads: int = 4
    ff: int = 4  # feed-forward width, times dim
    max_steps: int = 64  # code steps (frames / downsample) a motion may have
    cond_drop: float = 0.1  # share of steps without the caption (classifier-free guidance)


@dataclass
class OptimConfig:
    iters: int = 2000
    batch_size: int = 16
    lr: float = 2e-4
    lr_min: float = 2e-5
    warmup: int = 100
    weight_decay: float = 0.01
    grad_clip: float = 1.0

    def __post_init__(self):
        if self.iters < 1 or self.batch_size < 1:
            raise ValueError("optim.iters and optim.batch_size must be >= 1")
        if not 0 < self.lr_min <= self.lr:
            raise ValueError(f"optim: need 0 < lr_min ({self.lr_min}) <= lr ({self.lr})")


@dataclass
class LossConfig:
    theta: float = 1.0
    positions: float = 1.0
    commitment: float = 1.0  # times quantizer.commitment's beta
    # FK positions' frame-to-frame differences (T2M-GPT's velocity loss); 0: off. The
    # decoder repeats each step's features `stride` times, and without it the decoded
    # joints shake with the downsampling's period (models/nec-rvq6/card.md).
    velocity: float = 0.0


@dataclass
class RunConfig:
    name: str
    kind: str  # owo (pretraining), nec (OwO pretraining then TAT), zeropad, evaluator
    owo: OwOConfig = field(default_factory=OwOConfig)
    tat: TATConfig = field(default_factory=TATConfig)
    quantizer: QuantizerConfig = field(default_factory=QuantizerConfig)
    evaluator: EvaluatorConfig = field(default_factory=EvaluatorConfig)
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    owo_optim: OptimConfig = field(default_factory=lambda: OptimConfig(iters=1000, lr=5e-4))
    loss: LossConfig = field(default_factory=LossConfig)
    rest_pose_prob: float = 0.5  # rest-pose randomization, per training window
    # Skeleton-balanced sampling: each epoch draws its windows (as many as there are) with
    # weights n_s^-balance, n_s the windows of the window's skeleton: 0 shuffles every window
    # once (the shipped models), 0.5 weighs by 1/sqrt(n_s), 1 gives every skeleton one share.
    balance: float = 0.0
    # Bone-length jitter: each bone of a training window's skeleton scaled by a factor in
    # [1 - bone_jitter, 1 + bone_jitter] (tokenizers only; 0 in the shipped models).
    bone_jitter: float = 0.0
    # OwO pretraining on augmented skeletons: each drawn train skeleton is replaced, with
    # this probability, by a variant (necro.data.augmented_skeleton: joints folded, bones
    # scaled, a random rest pose). 0 in the shipped models.
    owo_augment: float = 0.0
    seed: int = 0
    log_every: int = 25
    ckpt_every: int = 200

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"config {self.name}: kind {self.kind!r} is not one of {KINDS}")
        if not 0.0 <= self.rest_pose_prob <= 1.0:
            raise ValueError(f"config {self.name}: rest_pose_prob must be in [0, 1]")
        if not 0.0 <= self.balance <= 1.0:
            raise ValueError(f"config {self.name}: balance must be in [0, 1]")
        if not 0.0 <= self.owo_augment <= 1.0:
            raise ValueError(f"config {self.name}: owo_augment must be in [0, 1]")
        if not 0.0 <= self.bone_jitter < 1.0:
            raise ValueError(f"config {self.name}: bone_jitter must be in [0, 1)")

    @property
    def variant(self) -> str:
        """CONTRACTS.md "Models" variant: nec-rvq, nec-vq, zeropad-rvq, evaluator or
        generator."""
        if self.kind in ("evaluator", "generator"):
            return self.kind
        if self.kind == "zeropad":
            return "zeropad-rvq"
        return f"nec-{self.quantizer.type}"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @staticmethod
    def from_dict(d: dict) -> RunConfig:
        parts = {
            "owo": OwOConfig,
            "tat": TATConfig,
            "quantizer": QuantizerConfig,
            "evaluator": EvaluatorConfig,
            "generator": GeneratorConfig,
            "optim": OptimConfig,
            "owo_optim": OptimConfig,
            "loss": LossConfig,
        }
        kw = {k: (parts[k](**v) if k in parts else v) for k, v in d.items()}
        return RunConfig(**kw)


def _paper_owo() -> OwOConfig:
    return OwOConfig(dim=512, blocks=8, heads=8, edge_dim=128)


def _paper_tat() -> TATConfig:
    # Paper: 3 blocks, 2 conv + 2 transformer layers each. The time strides are ours
    # (downsample r = 4, as MoMask's RVQ-VAE); the paper's figure is not in DESIGN.md.
    return TATConfig(
        dim=512,
        blocks=3,
        conv_layers=2,
        transformer_layers=2,
        heads=8,
        strides=[2, 2, 1],
        window=64,
        codes_to_joints=True,
        pool_queries=8,
        root_head=True,
    )


def _paper_optim() -> OptimConfig:
    return OptimConfig(iters=24000, batch_size=64, lr=2e-4, lr_min=2e-5, warmup=500)


def named(name: str) -> RunConfig:
    """The config called `name` (see NAMES), or read from `name` when it is a .json file."""
    if name.endswith(".json"):
        import json
        from pathlib import Path

        try:
            return RunConfig.from_dict(json.loads(Path(name).read_text()))
        except (OSError, ValueError, TypeError) as e:
            raise ValueError(f"{name}: not a config file ({e})") from e
    if name not in NAMES:
        raise ValueError(f"unknown config {name!r}; known: {', '.join(sorted(NAMES))}")
    return NAMES[name]()


def _rest_pose_prob(kind: str, paper: bool) -> float:
    # The zero-pad baseline sees no skeleton, so a randomized rest pose would give one
    # motion many Thetas it cannot tell apart: it trains on the data as built. The small
    # NEC configs do too: with 0.5, 2600 TAT steps gave dev test MPJPE 0.241 (human) and
    # 0.371 (quadruped) instead of 0.197 and 0.307 (models/nec-rvq6/card.md).
    return 0.5 if paper and kind != "zeropad" else 0.0


def _pretext(kind: str, owo: OwOConfig) -> OwOConfig:
    # NEC's OwO pretext is the paper's main model, Table 2 "0111": Dist., LCA and Con.,
    # without the Offset loss. Measured on the dev benchmark at the same steps and seed
    # against all four (models/nec-rvq6/card.md, small-nec-rvq6-owo1111): better MPJPE on
    # every subset, seen and unseen. The evaluator and OwO alone keep all four.
    owo.offset = kind != "nec"
    return owo


def _small(kind: str, name: str, qtype: str = "rvq", depth: int = 6) -> RunConfig:
    return RunConfig(
        name=name,
        kind=kind,
        owo=_pretext(kind, OwOConfig()),
        rest_pose_prob=_rest_pose_prob(kind, paper=False),
        tat=TATConfig(codes_to_joints=True, pool_queries=8, root_head=True),
        quantizer=QuantizerConfig(type=qtype, depth=depth, codebook_size=512),
        # Sized for at most 60 minutes on the 2-core CPU with --threads 1 (the shipped NEC:
        # 600 OwO + 5200 TAT steps; the evaluator ~4x faster per step). The ablation rows
        # in models/nec-rvq6/card.md ran at 2600 (--iters 2600).
        optim=OptimConfig(
            iters=4000 if kind == "evaluator" else 5200,
            batch_size=16,
            lr=5e-4,
            lr_min=5e-5,
            warmup=100,
        ),
        owo_optim=OptimConfig(iters=600, batch_size=16, lr=5e-4, lr_min=5e-5, warmup=50),
    )


def _paper(kind: str, name: str, qtype: str = "rvq", depth: int = 6) -> RunConfig:
    return RunConfig(
        name=name,
        kind=kind,
        rest_pose_prob=_rest_pose_prob(kind, paper=True),
        owo=_pretext(kind, _paper_owo()),
        tat=_paper_tat(),
        quantizer=QuantizerConfig(type=qtype, depth=depth, codebook_size=1024),
        evaluator=EvaluatorConfig(dim=512, hidden=256, transformer_layers=4, heads=8),
        optim=_paper_optim(),
        owo_optim=OptimConfig(iters=10000, batch_size=64, lr=2e-4, lr_min=2e-5, warmup=500),
        ckpt_every=1000,
        log_every=100,
    )


def _evaluator(cfg: RunConfig) -> RunConfig:
    # Its own seed, so its OwO (pretrained in its own first stage) is not the weights of the
    # tokenizers it judges, whose configs all use seed 0.
    cfg.seed = 1
    return cfg


def _generator(name: str, gen: GeneratorConfig, optim: OptimConfig) -> RunConfig:
    return RunConfig(name=name, kind="generator", generator=gen, optim=optim, rest_pose_prob=0.0)


NAMES = {
    # Sized for at most 60 minutes on the 2-core CPU (issue 20).
    "small-generator": lambda: _generator(
        "small-generator",
        GeneratorConfig(dim=128, layers=3, heads=4),
        OptimConfig(iters=3000, batch_size=32, lr=5e-4, lr_min=5e-5, warmup=100),
    ),
    "paper-generator": lambda: _generator(
        "paper-generator",
        GeneratorConfig(dim=384, layers=8, heads=6),
        OptimConfig(iters=50000, batch_size=64, lr=2e-4, lr_min=2e-5, warmup=2000),
    ),
    "small-owo": lambda: _small("owo", "small-owo"),
    # The one-codebook rows of Table 1, at the RVQ pair's 5200 TAT steps (earlier 2600).
    "small-nec-vq": lambda: _small("nec", "small-nec-vq", "vq", 1),
    "small-zeropad-rvq6": lambda: _small("zeropad", "small-zeropad-rvq6"),
    # The zero-pad baseline with one codebook: T2M-GPT's tokenizer shape (Table 1's first
    # row), variant zeropad-rvq of depth 1.
    "small-zeropad-vq": lambda: _small("zeropad", "small-zeropad-vq", "vq", 1),
    "small-evaluator": lambda: _evaluator(_small("evaluator", "small-evaluator")),
    "paper-owo": lambda: _paper("owo", "paper-owo"),
    "paper-nec-vq": lambda: _paper("nec", "paper-nec-vq", "vq", 1),
    "paper-zeropad-rvq6": lambda: _paper("zeropad", "paper-zeropad-rvq6"),
    "paper-zeropad-vq": lambda: _paper("zeropad", "paper-zeropad-vq", "vq", 1),
    "paper-evaluator": lambda: _evaluator(_paper("evaluator", "paper-evaluator")),
}


def _ablation(name: str, change) -> RunConfig:
    """small-nec-rvq6 with one change (issue 15's ablation rows: same steps, same seed)."""
    cfg = _small("nec", name)
    change(cfg)
    return cfg


# OwO pretext 1111 (Offset too): the config before small-nec-rvq6 took the paper's 0111.
NAMES["small-nec-rvq6-owo1111"] = lambda: _ablation(
    "small-nec-rvq6-owo1111", lambda c: setattr(c.owo, "offset", True)
)
NAMES["small-nec-rvq6-film"] = lambda: _ablation(
    "small-nec-rvq6-film", lambda c: setattr(c.tat, "film", True)
)
NAMES["small-nec-rvq6-virtual"] = lambda: _ablation(
    "small-nec-rvq6-virtual", lambda c: setattr(c.tat, "virtual_sum", True)
)
NAMES["small-nec-rvq6-balanced"] = lambda: _ablation(
    "small-nec-rvq6-balanced", lambda c: setattr(c, "balance", 0.5)
)
NAMES["small-nec-rvq6-lookup"] = lambda: _ablation(
    "small-nec-rvq6-lookup", lambda c: setattr(c.quantizer, "lookup_before_update", True)
)
NAMES["small-nec-rvq6-restpose"] = lambda: _ablation(
    "small-nec-rvq6-restpose", lambda c: setattr(c, "rest_pose_prob", 0.5)
)
NAMES["small-nec-rvq6-balanced-restpose"] = lambda: _ablation(
    "small-nec-rvq6-balanced-restpose",
    lambda c: (setattr(c, "balance", 0.5), setattr(c, "rest_pose_prob", 0.5)),
)
NAMES["small-nec-rvq6-owoaug"] = lambda: _ablation(
    "small-nec-rvq6-owoaug", lambda c: setattr(c, "owo_augment", 0.5)
)
# OwO's geometric terms end pretraining near 0.02 beside Con.'s 2.5: weights 10 / 1 / 0.1.
NAMES["small-nec-rvq6-owoweights"] = lambda: _ablation(
    "small-nec-rvq6-owoweights",
    lambda c: (setattr(c.owo, "geo_weight", 10.0), setattr(c.owo, "con_weight", 0.1)),
)


def _velocity(cfg: RunConfig) -> RunConfig:
    """The loss with T2M-GPT's velocity term at weight 10 (about a tenth of it at step 500)."""
    cfg.loss.velocity = 10.0
    return cfg


NAMES["small-nec-rvq6-velocity"] = lambda: _velocity(_small("nec", "small-nec-rvq6-velocity"))
# The zero-pad baseline with the same velocity loss: its row beside NEC's.
NAMES["small-zeropad-rvq6-velocity"] = lambda: _velocity(
    _small("zeropad", "small-zeropad-rvq6-velocity")
)
NAMES["small-nec-rvq6-bones"] = lambda: _ablation(
    "small-nec-rvq6-bones", lambda c: setattr(c, "bone_jitter", 0.2)
)
for _r in (1, 2, 4, 6, 8):
    NAMES[f"small-nec-rvq{_r}"] = lambda r=_r: _small("nec", f"small-nec-rvq{r}", "rvq", r)
    NAMES[f"paper-nec-rvq{_r}"] = lambda r=_r: _paper("nec", f"paper-nec-rvq{r}", "rvq", r)
