"""ONNX export of a run, with model.json and card.md (CONTRACTS.md "Models").

    python -m necro.export runs/NAME --out models/NAME [--default]

Files per kind (dynamic batch, T and J; float32 unless said):
- nec:       owo.onnx      (name_embeddings, parents int64, offsets)
                           -> joint_embeddings, global_embedding
             encoder.onnx  (theta, name_embeddings, parents, offsets) -> codes int64 (B, T/r, R)
             decoder.onnx  (codes, name_embeddings, parents, offsets of the TARGET) -> theta
- zeropad:   encoder.onnx  (theta) -> codes;  decoder.onnx (codes, parents) -> theta
- evaluator: owo.onnx, motion.onnx (theta + skeleton -> embedding), text.onnx (MiniLM
             text_embedding (B, 384) -> embedding)
- generator: masked.onnx   (tokens int64 (B, S), text_embedding, keep bool (B,), pad bool
                           (B, S)) -> logits (B, S, K) of the first RVQ layer
             residual.onnx (codes int64 (B, S, R), layer int64 (B,), text_embedding, keep,
                           pad) -> logits (B, S, K) of that layer (from the layers below it)
theta is (B, T, J, 9) as in the shards; T must be a multiple of `downsample` (pad by
repeating the last frame with zero displacement, crop after decoding). name_embeddings are
MiniLM (models/text-encoder) of the canonical joint names, as written. Every export is
checked against PyTorch in onnxruntime on inputs of another T and J than traced (max abs
diff in model.json's `parity`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch
from torch import nn

from .checkpoint import load_run
from .config import RunConfig
from .evaluator import Evaluator
from .factory import build_main, tokenizer_info
from .tat import NEC
from .text_encoder import DIM as NAME_DIM
from .zeropad import ZeroPad

OPSET = 17
DECODE_SMOOTHING = 1.0  # model.json decode_smoothing: sigma in frames
SKEL_IN = ["name_embeddings", "parents", "offsets"]
SKEL_AXES = {
    "name_embeddings": {0: "batch", 1: "joints"},
    "parents": {0: "batch", 1: "joints"},
    "offsets": {0: "batch", 1: "joints"},
}


class _OwO(nn.Module):
    def __init__(self, owo):
        super().__init__()
        self.owo = owo

    def forward(self, name_embeddings, parents, offsets):
        return self.owo(name_embeddings, parents, offsets)


class _Encode(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, theta, name_embeddings, parents, offsets):
        return self.m.encode(theta, name_embeddings, parents, offsets)


class _Decode(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, codes, name_embeddings, parents, offsets):
        return self.m.decode(codes, name_embeddings, parents, offsets)


class _ZEncode(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, theta):
        return self.m.encode(theta)


class _ZDecode(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, codes, parents):
        return self.m.decode(codes, parents)


class _Motion(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, theta, name_embeddings, parents, offsets):
        return self.m.embed_motion(theta, name_embeddings, parents, offsets)


class _Text(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, text_embedding):
        return self.m.text(text_embedding)


class _Masked(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, tokens, text_embedding, keep, pad):
        return self.m.masked(tokens, text_embedding, keep, pad)


class _Residual(nn.Module):
    def __init__(self, m):
        super().__init__()
        self.m = m

    def forward(self, codes, layer, text_embedding, keep, pad):
        return self.m.residual(codes, layer, text_embedding, keep, pad)


def generator_args(model, t: int, b: int, seed: int, residual: bool) -> dict:
    """Inputs of the generator's transformers: b clips of up to t steps (the last ones
    padded), one of them without its caption."""
    g = torch.Generator().manual_seed(seed)
    k, depth = model.masked.codebook, model.residual.depth
    lengths = torch.randint(1, t + 1, (b,), generator=g)
    lengths[0] = t
    pad = torch.arange(t)[None] >= lengths[:, None]
    keep = torch.ones(b, dtype=torch.bool)
    keep[-1] = False
    text = torch.nn.functional.normalize(torch.randn(b, NAME_DIM, generator=g), dim=-1)
    if residual:
        codes = torch.randint(0, k, (b, t, depth), generator=g)
        layer = torch.randint(1, depth, (b,), generator=g)
        return {"codes": codes, "layer": layer, "text_embedding": text, "keep": keep, "pad": pad}
    tokens = torch.randint(0, k + 1, (b, t), generator=g).masked_fill(pad, k + 1)
    return {"tokens": tokens, "text_embedding": text, "keep": keep, "pad": pad}


def sample_skeleton(j: int, seed: int) -> dict[str, torch.Tensor]:
    """A random tree of j joints (batch 1) for tracing and parity checks."""
    g = torch.Generator().manual_seed(seed)
    parents = torch.tensor(
        [-1] + [int(torch.randint(0, i, (1,), generator=g)) for i in range(1, j)]
    )
    emb = torch.nn.functional.normalize(torch.randn(1, j, NAME_DIM, generator=g), dim=-1)
    return {
        "name_embeddings": emb,
        "parents": parents.unsqueeze(0),
        "offsets": torch.randn(1, j, 3, generator=g) * 0.1,
    }


def sample_theta(t: int, j: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    theta = torch.randn(1, t, j, 9, generator=g) * 0.1
    theta[..., 3:9] += torch.tensor([1.0, 0, 0, 0, 1, 0])
    theta[:, :, 1:, 0:3] = 0
    theta[:, 0, 0, 0:3] = 0
    return theta


def _export(module, args: dict, outputs: list[str], axes: dict, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with torch.no_grad():
        torch.onnx.export(
            module.eval(),
            tuple(args.values()),
            str(tmp),
            input_names=list(args),
            output_names=outputs,
            dynamic_axes=axes,
            opset_version=OPSET,
            dynamo=False,
        )
    os.replace(tmp, path)


def _parity(module, args: dict, outputs: list[str], path: Path) -> float:
    """Max abs difference PyTorch vs onnxruntime (codes: the fraction that differ)."""
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(outputs, {k: v.numpy() for k, v in args.items()})
    with torch.no_grad():
        want = module.eval()(*args.values())
    want = want if isinstance(want, tuple) else (want,)
    worst = 0.0
    for g, w in zip(got, want, strict=True):
        w = w.numpy()
        if g.shape != w.shape:
            raise AssertionError(f"{path}: onnx shape {g.shape} != torch {w.shape}")
        if np.issubdtype(w.dtype, np.integer):
            worst = max(worst, float((g != w).mean()))
        else:
            worst = max(worst, float(np.abs(g - w).max()))
    return worst


def io_spec(path: Path) -> dict:
    """Input/output names, shapes (symbolic dims by name) and dtypes of an ONNX file."""
    m = onnx.load(str(path), load_external_data=False)

    def spec(v):
        t = v.type.tensor_type
        shape = [d.dim_param if d.dim_param else d.dim_value for d in t.shape.dim]
        dtype = onnx.helper.tensor_dtype_to_np_dtype(t.elem_type).name
        return {"name": v.name, "shape": shape, "dtype": dtype}

    return {
        "inputs": [spec(v) for v in m.graph.input],
        "outputs": [spec(v) for v in m.graph.output],
    }


def export_models(cfg: RunConfig, owo, model, out: Path) -> dict:
    """Write the ONNX files of cfg.kind into out; returns {role: (file, parity)}."""
    out.mkdir(parents=True, exist_ok=True)
    owo, model = owo.cpu().eval(), model.cpu().eval()
    files: dict[str, tuple[str, float]] = {}
    r = getattr(model, "downsample", 4)
    trace_t, trace_j, check_t, check_j = 4 * r, 7, 6 * r, 11

    def both(role, fname, wrapper, make_args, outputs, axes):
        _export(wrapper, make_args(trace_t, trace_j, 0), outputs, axes, out / fname)
        files[role] = (
            fname,
            _parity(wrapper, make_args(check_t, check_j, 1), outputs, out / fname),
        )

    def skel(t, j, seed):
        return sample_skeleton(j, seed)

    def with_theta(t, j, seed):
        return {"theta": sample_theta(t, j, seed), **sample_skeleton(j, seed)}

    theta_axes = {"theta": {0: "batch", 1: "frames", 2: "joints"}}
    if cfg.kind in ("nec", "evaluator", "owo"):
        both(
            "owo",
            "owo.onnx",
            _OwO(owo),
            skel,
            ["joint_embeddings", "global_embedding"],
            {
                **SKEL_AXES,
                "joint_embeddings": {0: "batch", 1: "joints"},
                "global_embedding": {0: "batch"},
            },
        )
    if cfg.kind == "nec":
        enc = _Encode(model)

        def codes_args(t, j, seed):
            a = with_theta(t, j, seed)
            with torch.no_grad():
                codes = enc(**a)
            return {"codes": codes, **sample_skeleton(j, seed + 10)}

        code_axes = {"codes": {0: "batch", 1: "steps"}}
        both(
            "encoder",
            "encoder.onnx",
            enc,
            with_theta,
            ["codes"],
            {**theta_axes, **SKEL_AXES, **code_axes},
        )
        both(
            "decoder",
            "decoder.onnx",
            _Decode(model),
            codes_args,
            ["theta"],
            {**code_axes, **SKEL_AXES, **theta_axes},
        )
    elif cfg.kind == "zeropad":
        enc = _ZEncode(model)

        def z_theta(t, j, seed):
            return {"theta": sample_theta(t, j, seed)}

        def z_codes(t, j, seed):
            with torch.no_grad():
                codes = enc(sample_theta(t, j, seed))
            return {"codes": codes, "parents": sample_skeleton(j, seed)["parents"]}

        code_axes = {"codes": {0: "batch", 1: "steps"}}
        both("encoder", "encoder.onnx", enc, z_theta, ["codes"], {**theta_axes, **code_axes})
        both(
            "decoder",
            "decoder.onnx",
            _ZDecode(model),
            z_codes,
            ["theta"],
            {**code_axes, "parents": {0: "batch", 1: "joints"}, **theta_axes},
        )
    elif cfg.kind == "generator":
        step_axes = {0: "batch", 1: "steps"}
        axes = {"text_embedding": {0: "batch"}, "keep": {0: "batch"}, "pad": step_axes}
        for role, wrapper, residual, first in [
            ("masked", _Masked(model), False, {"tokens": step_axes}),
            ("residual", _Residual(model), True, {"codes": step_axes, "layer": {0: "batch"}}),
        ]:
            _export(
                wrapper,
                generator_args(model, 8, 3, 0, residual),
                ["logits"],
                {**first, **axes, "logits": step_axes},
                out / f"{role}.onnx",
            )
            check = generator_args(model, 11, 4, 1, residual)
            files[role] = (
                f"{role}.onnx",
                _parity(wrapper, check, ["logits"], out / f"{role}.onnx"),
            )
    elif cfg.kind == "evaluator":
        both(
            "motion",
            "motion.onnx",
            _Motion(model),
            with_theta,
            ["embedding"],
            {**theta_axes, **SKEL_AXES, "embedding": {0: "batch"}},
        )

        def text_args(t, j, seed):
            g = torch.Generator().manual_seed(seed)
            return {
                "text_embedding": torch.nn.functional.normalize(
                    torch.randn(3 + seed, NAME_DIM, generator=g), dim=-1
                )
            }

        both(
            "text",
            "text.onnx",
            _Text(model),
            text_args,
            ["embedding"],
            {"text_embedding": {0: "batch"}, "embedding": {0: "batch"}},
        )
    return files


def model_json(cfg: RunConfig, files: dict, out: Path, default: bool, extra: dict) -> dict:
    kind = cfg.kind if cfg.kind in ("evaluator", "owo", "generator") else "tokenizer"
    meta = {
        "kind": kind,
        "default": default,
        "variant": cfg.variant if cfg.kind != "owo" else "owo",
        "name": out.name,
        "config": cfg.to_dict(),
        "onnx": {role: f for role, (f, _) in files.items()},
        "files": {f: io_spec(out / f) for f, _ in files.values()},
        "parity": {f: p for f, p in files.values()},
        "name_embeddings": "all-MiniLM-L6-v2 (models/text-encoder) of the canonical joint names "
        "of skeletons.parquet, as written",
        "theta": "(B, T, J, 9) float32, (t, j, c) as the shards' theta column",
    }
    if "train_skeletons" in extra:
        meta["train_skeletons"] = extra["train_skeletons"]
    if kind == "tokenizer":
        meta["quantizer"] = {
            "type": cfg.quantizer.type,
            "depth": cfg.quantizer.depth,
            "codebook_size": cfg.quantizer.codebook_size,
        }
        meta["downsample"] = cfg.tat.downsample
        meta["frames_multiple_of"] = cfg.tat.downsample
        # uvu low-passes the decoded Theta over time (src/features smooth_frames): the
        # decoder repeats each code step's features over its r frames, and shakes.
        meta["decode_smoothing"] = DECODE_SMOOTHING
    if cfg.kind == "zeropad":
        meta["max_joints"] = extra["max_joints"]
    if cfg.kind == "evaluator":
        meta["embedding_dim"] = cfg.evaluator.dim
    if cfg.kind == "generator":
        k = extra["codebook"]
        meta.pop("name_embeddings")
        meta.pop("theta")
        meta["tokenizer"] = Path(cfg.generator.tokenizer).name
        q = tokenizer_info(cfg)["quantizer"]
        meta["quantizer"] = {"type": q["type"], "depth": extra["depth"], "codebook_size": k}
        meta["tokens"] = {"mask": k, "pad": k + 1}
        meta["max_steps"] = cfg.generator.max_steps
        meta["lengths"] = extra["lengths"]
        meta["text_embedding"] = "all-MiniLM-L6-v2 (models/text-encoder) of the caption"
    return meta


def data_line(data: Path) -> str:
    """How the training data was made: the `uvu build` command from the dataset folder's
    build.json (its input relative to the project root, so no path of this machine), and
    the clips and skeletons it trained on."""
    build = data / "build.json"
    if not build.exists():
        return f"a dataset folder without build.json ({data.name})"
    b = json.loads(build.read_text())
    root = Path(__file__).resolve().parents[2]
    rel = os.path.relpath(b["input"], root)
    return f"`uvu build --source {b['source']} --input {rel} --pipeline {b['pipeline_file']}`"


RECONSTRUCTION_GIF = (
    "## Looking at it\n\n"
    "![The CMU walk of samples/ (left) and its reconstruction (right), joints coloured by "
    "their error: green none, red a quarter diameter or more](reconstruction.gif)\n\n"
    "Made by `scripts/examples.sh` (`uvu render CLEAN.bvh --compare RECONSTRUCTED.bvh "
    "--errors`, out/examples/walk_reconstructed.gif).\n"
)


def card(cfg: RunConfig, summary: dict, meta: dict, data: str, gif: bool = False) -> str:
    """card.md: data, steps, wall time, hardware, held-out figures; the original against
    the reconstruction (reconstruction.gif, `uvu render`) where the folder has it."""
    stages = summary.get("stages", {})
    lines = [
        f"# {meta['name']}",
        "",
        f"- kind: {meta['kind']}, variant: {meta['variant']}, "
        f"config: `{cfg.name}` (config.json beside this card)",
        f"- data: {data}",
    ]
    for s, v in stages.items():
        lines.append(
            f"- stage {s}: {v['steps']} steps, loss {v['first']['total']:.4g} -> "
            f"{v['last']['total']:.4g}"
        )
    lines += [
        f"- wall time: {summary.get('seconds', 0) / 60:.1f} min",
        f"- hardware: {summary.get('hardware', platform.processor() or platform.machine())}",
        "",
    ]
    if "test" in summary:
        lines += [
            "## Dev test split (training-side diagnostics; `uvu eval` gives the benchmark)",
            "",
            "| subset | clips | frames | MPJPE | MPJPE-NT | GeoDist (deg) |",
            "|---|---|---|---|---|---|",
        ]
        for sub, a in sorted(summary["test"].items()):
            lines.append(
                f"| {sub} | {a['clips']} | {a['frames']} | {a['mpjpe']:.4f} | "
                f"{a['mpjpe_nt']:.4f} | {a['geodist_deg']:.2f} |"
            )
        lines.append("")
    if summary.get("owo_test"):
        lines += ["## OwO on held-out skeletons", ""]
        lines += [f"- {k}: {v}" for k, v in summary["owo_test"].items()] + [""]
    if "labels" in summary:
        lines += [
            f"Evaluator labels: {summary['labels']} (necro/labels.py: Bandai file names, "
            "CMU trial descriptions, Labrador file names)",
            "",
        ]
    if gif:
        lines.append(RECONSTRUCTION_GIF)
    return "\n".join(lines)


def load_weights(folder: Path):
    """(config, main model in eval mode) from an exported folder's weights.pt."""
    state = torch.load(folder / "weights.pt", map_location="cpu", weights_only=False)
    cfg = RunConfig.from_dict(state["config"])
    model = build_main(cfg, None, state["extra"])
    model.load_state_dict(state["main"])
    return cfg, model.eval()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        prog="python -m necro.export",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("run", type=Path, help="a run folder written by necro.train")
    ap.add_argument("--out", type=Path, required=True, help="models/NAME")
    ap.add_argument("--default", action="store_true", help="mark it the default of its variant")
    ap.add_argument("--tolerance", type=float, default=1e-4, help="max abs diff allowed")
    args = ap.parse_args(argv)
    cfg, pre, model, state = load_run(args.run)
    if state.get("stage") != "done":
        raise SystemExit(f"{args.run}: training is not finished (stage {state.get('stage')})")
    main_model = model if model is not None else pre.owo
    owo = model.owo if isinstance(model, (NEC, Evaluator)) else pre.owo
    if isinstance(model, ZeroPad):
        owo = pre.owo
    files = export_models(cfg, owo, main_model, args.out)
    bad = {f: p for f, p in files.values() if p > args.tolerance}
    if bad:
        raise SystemExit(f"{args.out}: onnxruntime differs from PyTorch: {bad}")
    meta = model_json(cfg, files, args.out, args.default, state["extra"])
    (args.out / "model.json").write_text(json.dumps(meta, indent=2) + "\n")
    (args.out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2) + "\n")
    # The PyTorch weights too, for the eager-mode comparisons (scripts/bench_tokenizer.py).
    torch.save(
        {"config": cfg.to_dict(), "extra": state["extra"], "main": main_model.state_dict()},
        args.out / "weights.pt",
    )
    summary = state.get("summary", {})
    data = data_line(Path(state["data"])) if state.get("data") else "not recorded"
    if "train_skeletons" in meta:
        data += f", its train split ({len(meta['train_skeletons'])} skeletons)"
    gif = (args.out / "reconstruction.gif").is_file()
    (args.out / "card.md").write_text(card(cfg, summary, meta, data, gif))
    print(json.dumps({"out": str(args.out), "parity": meta["parity"]}, indent=2))


if __name__ == "__main__":
    main()
