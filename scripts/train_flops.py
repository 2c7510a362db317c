"""FLOPs and CPU time of one tokenizer training step (forward + backward of the Theta,
FK-position and commitment losses) for named configs, to size a run before starting it.

    .venv/bin/python scripts/train_flops.py [CONFIG ...] [--joints 25] [--frames 64]

FLOPs come from torch.utils.flop_counter on a batch of 2 random windows on one random
skeleton, scaled to the config's batch size and iterations; the time is one more step on
one CPU thread, scaled the same way.
"""

from __future__ import annotations

import argparse
import time

import torch
from necro.config import named
from necro.export import sample_skeleton, sample_theta
from necro.tat import NEC
from necro.train import TokenizerLoss
from necro.zeropad import ZeroPad
from torch.utils.flop_counter import FlopCounterMode


def step(loss, batch) -> None:
    out = loss(batch)
    sum(v for k, v in out.items() if not k.startswith("_")).backward()


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    ap.add_argument("configs", nargs="*", default=["small-nec-rvq6", "paper-nec-rvq6"])
    ap.add_argument("--joints", type=int, default=25)
    ap.add_argument("--frames", type=int, default=64)
    args = ap.parse_args()
    torch.set_num_threads(1)
    b, j, t = 2, args.joints, args.frames
    s = sample_skeleton(j, 0)
    batch = {
        "theta": sample_theta(t, j, 0).expand(b, -1, -1, -1).clone(),
        "name_emb": s["name_embeddings"].expand(b, -1, -1),
        "parents": s["parents"].expand(b, -1),
        "offsets": s["offsets"].expand(b, -1, -1),
        "mask": torch.ones(b, j, dtype=torch.bool),
    }
    for name in args.configs:
        cfg = named(name)
        if cfg.kind == "zeropad":
            model = ZeroPad(cfg.tat, cfg.quantizer, max_joints=j)
        else:
            model = NEC(cfg.owo, cfg.tat, cfg.quantizer)
        loss = TokenizerLoss(model, cfg).train()
        with FlopCounterMode(display=False) as fc:
            step(loss, batch)
        start = time.perf_counter()
        step(loss, batch)
        per_window = time.perf_counter() - start
        flops = fc.get_total_flops() / b
        n, iters = cfg.optim.batch_size, cfg.optim.iters
        print(
            f"{name}: {flops / 1e9:.2f} GFLOP per window (J={j}, T={t}); a step of batch {n}: "
            f"{flops * n / 1e12:.3f} TFLOP, {per_window / b * n:.1f} s on one CPU thread; "
            f"{iters} steps: {flops * n * iters / 1e15:.2f} PFLOP"
        )


if __name__ == "__main__":
    main()
