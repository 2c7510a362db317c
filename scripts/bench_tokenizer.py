"""Encode + decode throughput of a shipped tokenizer: Rust (`uvu eval`, ONNX Runtime) vs the
same model in PyTorch eager (fp32), on the same clips, in one script; and an int8 variant
(onnxruntime dynamic quantization of encoder and decoder) with its MPJPE next to fp32's.

    .venv/bin/python scripts/bench_tokenizer.py --model models/nec-rvq6 --data DIR \
        [--split test] [--threads 2] [--uvu target/debug/uvu] [--json OUT]

Rust runs `uvu eval --threads N` (N single-threaded ONNX Runtime copies of the tokenizer,
taking batches side by side); PyTorch runs with N intra-op threads. Both sides see the
dataset's clips of the split in batches of one skeleton and one length
(up to 32 clips, T padded to a multiple of r by repeating the last frame), as `uvu eval`
batches them; frames/s counts the clips' own frames. The figures are ratios measured in
this one run, on this machine.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch
from necro import data as D
from necro.export import load_weights
from necro.text_encoder import EmbeddingCache

REPO = Path(__file__).resolve().parents[1]


def batches(clips, skeletons, r, size=32):
    groups = defaultdict(list)
    for c in clips:
        groups[(c.skeleton, -(-c.frames // r) * r)].append(c)
    for (skel, t), members in sorted(groups.items()):
        for i in range(0, len(members), size):
            yield skeletons[skel], t, members[i : i + size]


def padded(c, t):
    x = np.repeat(c.theta[-1:], t - c.frames, axis=0)
    x[:, 0, 0:3] = 0.0
    return np.concatenate([c.theta, x]) if t > c.frames else c.theta


def torch_eager(model, zeropad, clips, skeletons, r, threads):
    """Seconds to encode and decode every clip (after one warm-up batch)."""
    torch.set_num_threads(threads)
    work = []
    for s, t, members in batches(clips, skeletons, r):
        theta = torch.from_numpy(np.stack([padded(c, t) for c in members]))
        b = len(members)
        skel = {
            "name_emb": torch.from_numpy(s.name_embeddings).expand(b, -1, -1),
            "parents": torch.from_numpy(s.parents).expand(b, -1),
            "offsets": torch.from_numpy(s.offsets).expand(b, -1, -1),
        }
        work.append((theta, skel))

    def run(theta, skel):
        if zeropad:
            return model.decode(model.encode(theta), skel["parents"])
        codes = model.encode(theta, skel["name_emb"], skel["parents"], skel["offsets"])
        return model.decode(codes, skel["name_emb"], skel["parents"], skel["offsets"])

    with torch.no_grad():
        run(*work[0])
        start = time.perf_counter()
        for w in work:
            run(*w)
        return time.perf_counter() - start


def uvu_eval(uvu, data, split, model, threads, out):
    subprocess.run(
        [str(uvu), "eval", "--data", str(data), "--split", split, "--model", str(model),
         "-o", str(out), "--threads", str(threads), "--repeats", "1"],
        check=True, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    return json.loads(out.read_text())["models"][0]


def int8_copy(model: Path, dest: Path) -> Path:
    from onnxruntime.quantization import QuantType, quantize_dynamic

    shutil.copytree(model, dest)
    meta = json.loads((dest / "model.json").read_text())
    for role in ("encoder", "decoder"):
        f = dest / meta["onnx"][role]
        quantize_dynamic(str(f), str(f), weight_type=QuantType.QInt8)
    meta["name"] = f"{meta['name']}-int8"
    meta["default"] = False
    (dest / "model.json").write_text(json.dumps(meta, indent=2))
    return dest


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    ap.add_argument("--model", type=Path, default=REPO / "models" / "nec-rvq6")
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--uvu", type=Path, default=REPO / "target" / "debug" / "uvu")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    args = ap.parse_args()

    cfg, model = load_weights(args.model)
    zeropad = cfg.kind == "zeropad"
    r = cfg.tat.downsample
    skeletons = D.read_skeletons(args.data)
    clips = D.read_clips(args.data, (args.split,) if args.split != "all" else None)
    D.attach_name_embeddings(skeletons, EmbeddingCache(None))
    frames = sum(c.frames for c in clips)
    eager_s = torch_eager(model, zeropad, clips, skeletons, r, args.threads)

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fp32 = uvu_eval(
            args.uvu, args.data, args.split, args.model, args.threads, tmp / "a.json"
        )
        q = int8_copy(args.model, tmp / "int8")
        int8 = uvu_eval(
            args.uvu, args.data, args.split, q, args.threads, tmp / "b.json"
        )

    def fps(entry):
        return entry["timing"]["frames_per_second"]

    mpjpe = {
        s: (fp32["subsets"][s]["mpjpe"], int8["subsets"][s]["mpjpe"])
        for s in fp32["subsets"]
    }
    out = {
        "model": str(args.model),
        "data": str(args.data),
        "split": args.split,
        "clips": len(clips),
        "frames": frames,
        "threads": args.threads,
        "pytorch_eager_fp32_frames_per_s": frames / eager_s,
        "rust_ort_fp32_frames_per_s": fps(fp32),
        "rust_ort_int8_frames_per_s": fps(int8),
        "ratio_rust_fp32_vs_eager": fps(fp32) / (frames / eager_s),
        "ratio_rust_int8_vs_eager": fps(int8) / (frames / eager_s),
        "mpjpe_fp32_int8": mpjpe,
        "mpjpe_int8_change_pct": {
            s: 100 * (b / a - 1) for s, (a, b) in mpjpe.items() if a
        },
    }
    print(json.dumps(out, indent=2))
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
