"""Training: one command per model, resumable, under torchrun (DDP) or alone.

    python -m necro.train --config small-nec-rvq6 --data DIR --out runs/NAME
    torchrun --nproc_per_node 2 -m necro.train --config ... (gloo on CPU, nccl on GPU)

Stages: `owo` (OwO pretraining on the train skeletons, paper C.2; kinds owo, nec and
evaluator), then `main` (TAT / the zero-pad baseline / the evaluator, OwO frozen). State is
saved atomically to OUT/ckpt.pt (tmp + rename) every `ckpt_every` steps and at each stage's
end, with the config; rerunning the same command resumes. OUT/loss-curve.png plots the
losses; OUT/summary.json gives held-out diagnostics (training-side only: the benchmark
metrics are Rust's `uvu eval`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

# The models (necro.factory), the checkpoint file (necro.checkpoint), torchrun (necro.dist)
# and the dataset (necro.corpus) live apart from the loop, as export and report need them too.
from . import data as D
from .checkpoint import save_atomic
from .config import RunConfig, named
from .corpus import Corpus
from .dist import Dist
from .evaluator import Evaluator
from .factory import OwOPretrain, build_main, tokenizer_info
from .generator import GeneratorLoss, code_batches, encode_clips
from .geometry import forward_kinematics, randomize_rest_pose
from .layers import masked_mse
from .report import owo_report, tokenizer_report
from .tat import THETA_SCALE
from .text_encoder import EmbeddingCache

# ---------------------------------------------------------------- the loss modules (DDP units)
# The OwO stage's unit is necro.factory.OwOPretrain: its state dict is also the checkpoint's
# "owo_pretrain", which loading needs without the trainer.


def jitter_bones(offsets: torch.Tensor, jitter: float) -> torch.Tensor:
    """Every bone of every skeleton (B, J, 3) scaled by its own factor in [1 - jitter,
    1 + jitter]: other proportions for the same local rotations (Theta is unchanged, the
    positions it gives move)."""
    k = 1.0 + jitter * (2.0 * torch.rand(offsets.shape[:2], device=offsets.device) - 1.0)
    return offsets * k.unsqueeze(-1)


def velocity_loss(pos: torch.Tensor, ref: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean squared error of the frame-to-frame steps of joint positions (B, T, J, 3):
    shaking counts, a constant offset does not."""
    return masked_mse(pos.diff(dim=1), ref.diff(dim=1), mask)


class TokenizerLoss(nn.Module):
    """NEC or zero-pad model; forward(batch) -> Theta, FK-position and commitment losses.
    Rest-pose randomization (paper appendix eqs 1-4) on a fraction of the training windows."""

    def __init__(self, model: nn.Module, cfg: RunConfig):
        super().__init__()
        self.model, self.cfg = model, cfg

    def forward(self, batch):
        theta, skel = (
            batch["theta"],
            {k: batch[k] for k in ("name_emb", "parents", "offsets", "mask")},
        )
        if self.training and self.cfg.rest_pose_prob > 0:
            b, t = theta.shape[:2]
            t0 = torch.randint(0, t, (b,), device=theta.device)
            new_theta, new_off = randomize_rest_pose(theta, skel["parents"], skel["offsets"], t0)
            pick = torch.rand(b, device=theta.device) < self.cfg.rest_pose_prob
            theta = torch.where(pick.view(b, 1, 1, 1), new_theta, theta)
            skel["offsets"] = torch.where(pick.view(b, 1, 1), new_off, skel["offsets"])
        if self.training and self.cfg.bone_jitter > 0:
            skel["offsets"] = jitter_bones(skel["offsets"], self.cfg.bone_jitter)
        out, _, commit, ppl = self.model(theta, skel)
        pos, _ = forward_kinematics(out, skel["parents"], skel["offsets"])
        ref, _ = forward_kinematics(theta, skel["parents"], skel["offsets"])
        w, scale = self.cfg.loss, THETA_SCALE.to(theta)
        velocity = {}
        if w.velocity > 0:
            velocity["velocity"] = w.velocity * velocity_loss(pos, ref, skel["mask"])
        return {
            "theta": w.theta * masked_mse(out * scale, theta * scale, skel["mask"]),
            "positions": w.positions * masked_mse(pos, ref, skel["mask"]),
            **velocity,
            "commit": w.commitment * self.cfg.quantizer.commitment * commit,
            # Code usage per RVQ stage: stage 1 as before, then one entry per later stage.
            "_perplexity": ppl[0].detach(),
            **{f"_perplexity{r + 1}": p.detach() for r, p in enumerate(ppl[1:], 1)},
        }


class EvaluatorLoss(nn.Module):
    def __init__(self, model: Evaluator):
        super().__init__()
        self.model = model

    def forward(self, batch):
        z = self.model.embed_motion(
            batch["theta"], batch["name_emb"], batch["parents"], batch["offsets"], batch["mask"]
        )
        t = self.model.text(batch["text_emb"])
        return {"infonce": self.model.loss(z, t, batch["label_id"])}


# ---------------------------------------------------------------- helpers


def lr_at(step: int, optim) -> float:
    """Linear warmup, then cosine from lr to lr_min over the remaining iterations."""
    if step < optim.warmup:
        return optim.lr * (step + 1) / optim.warmup
    p = min(1.0, (step - optim.warmup) / max(1, optim.iters - optim.warmup))
    return optim.lr_min + 0.5 * (optim.lr - optim.lr_min) * (1 + math.cos(math.pi * p))


def to(batch: dict, device) -> dict:
    return {k: (v.to(device) if torch.is_tensor(v) else v) for k, v in batch.items()}


def plot_losses(history: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = [s for s in ("owo", "main") if history.get(s)]
    if not stages:
        return
    fig, axes = plt.subplots(1, len(stages), figsize=(6 * len(stages), 4), squeeze=False)
    for ax, s in zip(axes[0], stages, strict=True):
        rows = history[s]
        for k in rows[0]:
            if k in ("step", "lr") or k.startswith("_"):
                continue
            ax.plot([r["step"] for r in rows], [r[k] for r in rows], label=k)
        ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.set_title(f"stage {s}")
        ax.legend()
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    os.replace(tmp, path)


# ---------------------------------------------------------------- data per stage


def skeleton_batches(corpus: Corpus, cfg: RunConfig, dist: Dist, step: int):
    """Endless random batches of train skeletons (seeded by step and rank)."""
    train = sorted(h for h, s in corpus.skel_split.items() if s == "train")
    rng = random.Random(cfg.seed * 7919 + step * 31 + dist.rank)
    augment = np.random.default_rng(cfg.seed * 7919 + step * 31 + dist.rank)
    while True:
        skels = [corpus.skeletons[rng.choice(train)] for _ in range(cfg.owo_optim.batch_size)]
        if cfg.owo_augment > 0:
            pick = augment.random(len(skels)) < cfg.owo_augment
            skels = [
                D.augmented_skeleton(s, augment) if p else s
                for s, p in zip(skels, pick, strict=True)
            ]
        yield corpus.batch_of(skels)


def generator_batches(corpus: Corpus, cfg: RunConfig, clips, out: Path, state: dict):
    """Batches of the codes of the captioned clips (encoded once by the tokenizer, cached
    in the run's cache), each with one of its captions' embeddings."""
    clips = [c for c in clips if c.texts and len(c.theta) >= 4]
    path = out / "cache" / "codes.npz"
    cached = dict(np.load(path)) if path.exists() else {}
    missing = [c for c in clips if c.id not in cached]
    if missing:
        info = tokenizer_info(cfg)
        cached.update(encode_clips(missing, corpus.skeletons, Path(info["dir"])))
        np.savez(path, **cached)
    steps = cfg.generator.max_steps
    codes = [cached[c.id][:steps] for c in clips]
    vocab = sorted({t for c in clips for t in c.texts})
    emb = EmbeddingCache(out / "cache" / "captions.npz").get(vocab)
    index = {t: i for i, t in enumerate(vocab)}
    texts = [emb[[index[t] for t in c.texts]] for c in clips]
    # Code-step lengths of the training clips: what `uvu generate` samples a length from.
    state["extra"]["lengths"] = sorted(len(c) for c in codes)
    state["extra"]["captions"] = {"clips": len(clips), "distinct": len(vocab)}
    return code_batches(codes, texts, cfg.optim.batch_size, cfg.seed, state["step"])


def window_batches(corpus, clips, cfg, dist, step, window, multiple, extra=None):
    """Endless bucketed batches of windows; resumes at the epoch that `step` falls in."""
    windows = D.make_windows(clips, window, multiple)
    joints = [clips[w.clip].theta.shape[1] for w in windows]
    sampler = D.BucketBatches(
        windows,
        joints,
        cfg.optim.batch_size,
        cfg.seed,
        dist.rank,
        dist.world,
        min_size=2 if extra is not None else 1,  # the evaluator contrasts within a batch
        weights=D.skeleton_weights(clips, windows, cfg.balance) if cfg.balance else None,
    )
    per_epoch = max(1, len(sampler.epoch(0)))
    epoch, skip = divmod(step, per_epoch)
    while True:
        for idx in sampler.epoch(epoch):
            if skip:
                skip -= 1
                continue
            ws = [windows[i] for i in idx]
            b = D.motion_batch(clips, corpus.skeletons, ws)
            if extra is not None:
                b.update(extra(ws))
            yield b
        epoch += 1


# ---------------------------------------------------------------- the loop


class Paused(Exception):
    """The wall-clock budget (--max-minutes) ran out; the state is checkpointed."""


DEADLINE = {"at": None}  # time.time() after which a stage checkpoints and stops


def run_stage(name, module, params, optim_cfg, batches, state, out, cfg, dist, unused=False):
    """Train `module` (forward(batch) -> losses) from state['step'] to optim_cfg.iters."""
    device = dist.device
    module.to(device).train()
    wrapped = dist.wrap(module, unused)
    opt = torch.optim.AdamW(params, lr=optim_cfg.lr, weight_decay=optim_cfg.weight_decay)
    if state.get("opt") is not None:
        opt.load_state_dict(state["opt"])
    step = state["step"]
    hist = state["history"].setdefault(name, [])
    acc: dict[str, list[float]] = {}
    bar = tqdm(
        total=optim_cfg.iters,
        initial=step,
        desc=f"{cfg.name}:{name}",
        disable=not dist.main,
        dynamic_ncols=True,
    )
    t_start = time.time()

    def checkpoint():
        state.update(step=step, opt=opt.state_dict())
        if dist.main:
            state["models"] = {k: m.state_dict() for k, m in state["modules"].items()}
            save_atomic({k: v for k, v in state.items() if k != "modules"}, out / "ckpt.pt")
            plot_losses(state["history"], out / "loss-curve.png")

    while step < optim_cfg.iters:
        batch = to(next(batches), device)
        for g in opt.param_groups:
            g["lr"] = lr_at(step, optim_cfg)
        losses = wrapped(batch)
        total = sum(v for k, v in losses.items() if not k.startswith("_"))
        if not torch.isfinite(total):
            raise FloatingPointError(f"{cfg.name}: stage {name}, step {step}: loss {total.item()}")
        opt.zero_grad(set_to_none=True)
        total.backward()
        torch.nn.utils.clip_grad_norm_(params, optim_cfg.grad_clip)
        opt.step()
        step += 1
        for k, v in losses.items():
            acc.setdefault(k, []).append(float(dist.mean(v.detach())))
        if step % cfg.log_every == 0 or step == optim_cfg.iters:
            row = {"step": step, "lr": lr_at(step - 1, optim_cfg)}
            row.update({k: float(np.mean(v)) for k, v in acc.items()})
            row["total"] = float(
                sum(v for k, v in row.items() if k not in ("step", "lr") and not k.startswith("_"))
            )
            hist.append(row)
            acc.clear()
            bar.set_postfix(loss=f"{row['total']:.4g}")
        bar.update(1)
        if step % cfg.ckpt_every == 0 and step < optim_cfg.iters:
            checkpoint()
        if DEADLINE["at"] is not None and step < optim_cfg.iters:
            late = torch.tensor(float(time.time() > DEADLINE["at"]))
            if dist.mean(late) > 0:  # every rank stops at the same step
                bar.close()
                state["seconds"] = state.get("seconds", 0.0) + time.time() - t_start
                checkpoint()
                raise Paused(f"{cfg.name}: stage {name} paused at step {step}; rerun to resume")
    bar.close()
    state["seconds"] = state.get("seconds", 0.0) + time.time() - t_start
    state.update(stage_done=name)
    checkpoint()
    return step


def train(
    cfg: RunConfig,
    data: Path,
    out: Path,
    corpus_root: Path | None = None,
    dump_replicas: bool = False,
) -> dict:
    """Run (or resume) the config's stages; returns the final state (rank 0's view)."""
    dist = Dist()
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / "ckpt.pt"
    state = {
        "config": cfg.to_dict(),
        "stage": "owo",
        "step": 0,
        "history": {},
        "extra": {},
        "data": str(data),
    }
    if ckpt.exists():
        saved = torch.load(ckpt, map_location="cpu", weights_only=False)
        # Read through from_dict, so that fields added since (at their defaults) agree.
        if RunConfig.from_dict(saved["config"]).to_dict() != cfg.to_dict():
            raise ValueError(
                f"{ckpt}: written by another config ({saved['config']['name']}); "
                "use another --out or the same config"
            )
        state = saved
        if dist.main:
            print(f"resuming {ckpt}: stage {state['stage']}, step {state['step']}")
    torch.manual_seed(cfg.seed + 1000 * state["step"] + dist.rank)
    corpus = Corpus(data, out / "cache", dist, corpus_root)
    models = state.get("models", {})

    # Stage 1: OwO pretraining.
    pre = OwOPretrain(cfg)
    if "owo_pretrain" in models:
        pre.load_state_dict(models["owo_pretrain"])
    state["modules"] = {"owo_pretrain": pre}
    if cfg.kind in ("owo", "nec", "evaluator") and state["stage"] == "owo":
        run_stage(
            "owo",
            pre,
            list(pre.parameters()),
            cfg.owo_optim,
            skeleton_batches(corpus, cfg, dist, state["step"]),
            state,
            out,
            cfg,
            dist,
            unused=True,
        )
        state.update(stage="main", step=0, opt=None)
        if dist.main:
            state["models"] = {"owo_pretrain": pre.state_dict()}
            save_atomic({k: v for k, v in state.items() if k != "modules"}, ckpt)
    if cfg.kind == "owo":
        state["stage"] = "done"
    if cfg.kind in ("zeropad", "generator") and state["stage"] == "owo":
        state["stage"] = "main"  # the baseline and the generator have no OwO
    if state["stage"] == "main":
        model = build_main(cfg, corpus, state["extra"])
        if hasattr(model, "owo"):
            model.owo.load_state_dict(pre.owo.state_dict())
            model.owo.requires_grad_(False)
        if "main" in models:
            model.load_state_dict(models["main"])
        state["modules"] = {"owo_pretrain": pre, "main": model}
        params = [p for p in model.parameters() if p.requires_grad]
        train_clips = corpus.clips_of("train")
        # The skeletons this model is trained on: what `uvu eval` counts as seen.
        state["extra"]["train_skeletons"] = sorted({c.skeleton for c in train_clips})
        if cfg.kind == "generator":
            loss_mod = GeneratorLoss(model, cfg.generator)
            batches = generator_batches(corpus, cfg, train_clips, out, state)
        elif cfg.kind == "evaluator":
            loss_mod = EvaluatorLoss(model)
            labels = corpus.labels(train_clips)
            keep = [i for i, lab in enumerate(labels) if lab]
            train_clips = [train_clips[i] for i in keep]
            texts = [labels[i] for i in keep]
            vocab = sorted(set(texts))
            emb = torch.from_numpy(EmbeddingCache(out / "cache" / "labels.npz").get(vocab))
            if state["step"] == 0:
                model.text.center.copy_(emb.mean(0))
            ids = {t: i for i, t in enumerate(vocab)}
            clip_label = [ids[t] for t in texts]
            state["extra"]["labels"] = {"clips": len(train_clips), "distinct": len(vocab)}

            def extra(ws):
                lid = torch.tensor([clip_label[w.clip] for w in ws])
                return {"label_id": lid, "text_emb": emb[lid]}

            batches = window_batches(
                corpus, train_clips, cfg, dist, state["step"], cfg.evaluator.window, 4, extra
            )
        else:
            loss_mod = TokenizerLoss(model, cfg)
            batches = window_batches(
                corpus, train_clips, cfg, dist, state["step"], cfg.tat.window, cfg.tat.downsample
            )
        run_stage("main", loss_mod, params, cfg.optim, batches, state, out, cfg, dist)
        state["stage"] = "done"
    if dist.main:
        state["summary"] = summarize(cfg, corpus, state)
        (out / "summary.json").write_text(json.dumps(state["summary"], indent=2) + "\n")
        (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2) + "\n")
        state["models"] = {k: m.state_dict() for k, m in state["modules"].items()}
        save_atomic({k: v for k, v in state.items() if k != "modules"}, ckpt)
        plot_losses(state["history"], out / "loss-curve.png")
    if dump_replicas:
        # Parameters and buffers (the EMA codebooks) of every module, in a fixed order.
        tensors = [t for m in state["modules"].values() for t in m.state_dict().values()]
        flat = torch.cat([t.detach().float().flatten().cpu() for t in tensors])
        torch.save(flat, out / f"replica-{dist.rank}.pt")
    dist.barrier()
    if dist.world > 1:
        torch.distributed.destroy_process_group()
    return state


def hardware() -> str:
    if torch.cuda.is_available():
        return f"{torch.cuda.get_device_name()} ({torch.cuda.device_count()} GPU)"
    return f"CPU, {os.cpu_count()} cores, {torch.get_num_threads()} torch threads"


def summarize(cfg: RunConfig, corpus: Corpus, state: dict) -> dict:
    """Losses at the start and end of each stage, wall time and held-out diagnostics."""
    s = {
        "config": cfg.name,
        "seconds": round(state.get("seconds", 0.0), 1),
        "stages": {},
        "hardware": hardware(),
        "data": state.get("data"),
    }
    for name, rows in state["history"].items():
        if rows:
            s["stages"][name] = {"steps": rows[-1]["step"], "first": rows[0], "last": rows[-1]}
    mods = state["modules"]
    if cfg.kind in ("owo", "nec", "evaluator"):
        s["owo_test"] = owo_report(mods["owo_pretrain"], corpus, "test")
    if cfg.kind in ("nec", "zeropad") and "main" in mods:
        s["test"] = tokenizer_report(mods["main"], corpus.clips_of("test"), corpus)
    if "labels" in state["extra"]:
        s["labels"] = state["extra"]["labels"]
    return s


def parse_overrides(cfg: RunConfig, args) -> RunConfig:
    d = cfg.to_dict()
    if args.iters is not None:
        d["optim"]["iters"] = args.iters
        d["optim"]["warmup"] = min(d["optim"]["warmup"], max(1, args.iters // 10))
    if args.owo_iters is not None:
        d["owo_optim"]["iters"] = args.owo_iters
        d["owo_optim"]["warmup"] = min(d["owo_optim"]["warmup"], max(1, args.owo_iters // 10))
    if args.log_every is not None:
        d["log_every"] = args.log_every
    if args.batch_size is not None:
        d["optim"]["batch_size"] = d["owo_optim"]["batch_size"] = args.batch_size
    if args.seed is not None:
        d["seed"] = args.seed
    return RunConfig.from_dict(d)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        prog="python -m necro.train",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--config", required=True, help="a named config (necro.config.NAMES)")
    ap.add_argument("--data", type=Path, required=True, help="a uvu dataset folder")
    ap.add_argument("--out", type=Path, required=True, help="the run folder (resumed if present)")
    ap.add_argument(
        "--corpus",
        type=Path,
        default=Path(__file__).resolve().parents[3] / "shared/data",
        help="the raw corpus root, for the CMU index of the evaluator's labels",
    )
    ap.add_argument("--iters", type=int, help="override optim.iters (main stage)")
    ap.add_argument("--owo-iters", type=int, help="override owo_optim.iters")
    ap.add_argument("--batch-size", type=int, help="override both stages' batch size")
    ap.add_argument("--seed", type=int, help="override seed (initialization and batches)")
    ap.add_argument(
        "--threads",
        type=int,
        help="torch CPU threads (1 is fastest on a machine shared with others)",
    )
    ap.add_argument("--log-every", type=int, help="override log_every (steps per loss row)")
    ap.add_argument(
        "--max-minutes",
        type=float,
        help="stop, checkpointed, after this much wall time (exit 3); rerun to resume",
    )
    ap.add_argument(
        "--dump-replicas",
        action="store_true",
        help="write each rank's parameters to OUT/replica-RANK.pt (the DDP test)",
    )
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    cfg = parse_overrides(named(args.config), args)
    corpus = args.corpus if args.corpus.exists() else None
    if args.max_minutes is not None:
        DEADLINE["at"] = time.time() + 60 * args.max_minutes
    try:
        state = train(cfg, args.data, args.out, corpus, args.dump_replicas)
    except Paused as e:
        print(e)
        raise SystemExit(3) from None
    if "summary" in state:
        print(json.dumps(state["summary"], indent=2))


if __name__ == "__main__":
    main()
