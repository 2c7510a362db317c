"""Reference metrics in NumPy/SciPy for tests/metrics.rs: an independent implementation.

Reads a JSON case (path in argv[1]) and prints a JSON object with the same metrics.
"""

import json
import sys

import numpy as np
from scipy import linalg


def rot6d_to_matrix(r6):
    a, b = r6[..., 0:3], r6[..., 3:6]
    x = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - (x * b).sum(-1, keepdims=True) * x
    y = b / np.linalg.norm(b, axis=-1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)  # columns x, y, z


def positions(parents, offsets, theta, start, translate):
    t, j, _ = theta.shape
    rot = rot6d_to_matrix(theta[..., 3:9].astype(np.float64))
    roots = start + np.cumsum(theta[:, 0, 0:3].astype(np.float64), axis=0)
    if not translate:
        roots = np.zeros_like(roots)
    glob = np.zeros((t, j, 3, 3))
    pos = np.zeros((t, j, 3))
    for k, p in enumerate(parents):
        if p < 0:
            glob[:, k] = rot[:, k]
            pos[:, k] = roots
        else:
            glob[:, k] = glob[:, p] @ rot[:, k]
            pos[:, k] = pos[:, p] + np.einsum("tab,b->ta", glob[:, p], offsets[k])
    return pos


def geodesic_deg(a, b):
    cos = (np.trace(np.swapaxes(a, -1, -2) @ b, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def fid(real, gen):
    mr, mg = real.mean(0), gen.mean(0)
    sr, sg = np.cov(real, rowvar=False), np.cov(gen, rowvar=False)
    cross = linalg.sqrtm(sr @ sg).real
    return float(((mr - mg) ** 2).sum() + np.trace(sr + sg - 2.0 * cross))


def retrieval(text, motion, order, batch):
    n = len(order) // batch * batch
    hits = np.zeros(3)
    matching = 0.0
    for s in range(0, n, batch):
        idx = np.array(order[s : s + batch])
        d = np.linalg.norm(text[idx][:, None, :] - motion[idx][None, :, :], axis=-1)
        own = np.diag(d)
        closer = (d < own[:, None]).sum(1)
        for k in range(3):
            hits[k] += (closer <= k).sum()
        matching += own.sum()
    return (hits / n).tolist(), matching / n


def main():
    case = json.load(open(sys.argv[1]))
    parents = case["parents"]
    offsets = np.array(case["offsets"]).reshape(-1, 3)
    j = len(parents)
    truth = np.array(case["truth"], dtype=np.float32).reshape(-1, j, 9)
    pred = np.array(case["pred"], dtype=np.float32).reshape(-1, j, 9)
    start = np.array(case["start"])
    errs = {}
    for key, translate in (("mpjpe", True), ("mpjpe_nt", False)):
        a = positions(parents, offsets, truth, start, translate)
        b = positions(parents, offsets, pred, start, translate)
        errs[key] = float(np.linalg.norm(a - b, axis=-1).mean())
    ra, rb = rot6d_to_matrix(truth[..., 3:9].astype(np.float64)), rot6d_to_matrix(pred[..., 3:9].astype(np.float64))
    errs["geodist_deg"] = float(geodesic_deg(ra, rb).mean())
    real, gen = np.array(case["real"]), np.array(case["gen"])
    errs["fid"] = fid(real, gen)
    rp, ms = retrieval(np.array(case["text"]), np.array(case["motion"]), case["order"], 32)
    errs["r_precision"] = rp
    errs["matching_score"] = ms
    print(json.dumps(errs))


main()
