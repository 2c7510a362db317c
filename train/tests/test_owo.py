"""OwO: graph, LCA, tree reconstruction, forward and the pretext losses."""

import numpy as np
import torch

from necro.config import OwOConfig
from necro.owo import NONE, TO_CHILD, TO_PARENT, OwO, PretextHeads, graph, lca_matrix, tree_from_lca


def random_tree(j, rng):
    parents = np.full(j, -1, dtype=np.int64)
    for i in range(1, j):
        parents[i] = rng.integers(0, i)
    return parents


def test_lca_of_a_small_tree():
    #      0
    #    1   4
    #   2 3   5
    parents = np.array([-1, 0, 1, 1, 0, 4])
    lca = lca_matrix(parents)
    assert lca[2, 3] == 1 and lca[2, 5] == 0 and lca[5, 4] == 4 and lca[3, 3] == 3
    np.testing.assert_array_equal(lca, lca.T)


def test_tree_reconstruction_from_true_lcas_is_exact():
    rng = np.random.default_rng(0)
    for j in [1, 2, 5, 21, 60, 99]:
        for _ in range(5):
            parents = random_tree(j, rng)
            np.testing.assert_array_equal(tree_from_lca(lca_matrix(parents)), parents)
    # A chain and a star, the two extremes.
    chain = np.arange(-1, 30)
    np.testing.assert_array_equal(tree_from_lca(lca_matrix(chain)), chain)
    star = np.array([-1] + [0] * 30)
    np.testing.assert_array_equal(tree_from_lca(lca_matrix(star)), star)


def test_tree_reconstruction_survives_one_wrong_lca():
    parents = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7])
    lca = lca_matrix(parents)
    lca[3, 6] = lca[6, 3] = 5  # wrong: should be 0
    rebuilt = tree_from_lca(lca)
    np.testing.assert_array_equal(rebuilt, parents)


def test_graph_edges():
    parents = torch.tensor([[-1, 0, 1, -1]])
    mask = torch.tensor([[True, True, True, False]])
    offsets = torch.tensor([[[0.0, 0, 0], [0, 1, 0], [0, 0, 2], [0, 0, 0]]])
    types, vec = graph(parents, offsets, mask)
    assert types.shape == (1, 5, 5)
    assert types[0, 1, 0] == TO_PARENT and types[0, 0, 1] == TO_CHILD
    assert types[0, 3, 4] == NONE and types[0, 4, 3] == NONE  # padding: no global link
    assert types[0, 2, 4] != NONE and types[0, 4, 2] != NONE
    # p_j - p_i: from joint 1 to its child 2 is offset_2; back is -offset_2.
    np.testing.assert_array_equal(vec[0, 1, 2], [0, 0, 2])
    np.testing.assert_array_equal(vec[0, 2, 1], [0, 0, -2])


def small_batch():
    gen = torch.Generator().manual_seed(0)
    parents = torch.tensor([[-1, 0, 1, 1, 0], [-1, 0, 1, -1, -1]])
    mask = torch.tensor([[True] * 5, [True] * 3 + [False] * 2])
    emb = torch.nn.functional.normalize(torch.randn(2, 5, 384, generator=gen), dim=-1)
    emb[~mask] = 0
    offsets = torch.randn(2, 5, 3, generator=gen) * 0.2
    offsets[~mask] = 0
    lca = torch.stack(
        [
            torch.from_numpy(lca_matrix(np.array([-1, 0, 1, 1, 0]))),
            torch.from_numpy(np.pad(lca_matrix(np.array([-1, 0, 1])), (0, 2))),
        ]
    )
    return {"name_emb": emb, "parents": parents, "offsets": offsets, "mask": mask, "lca": lca}


def test_owo_padding_does_not_change_real_joints():
    torch.manual_seed(0)
    cfg = OwOConfig(dim=32, blocks=2, heads=4, edge_dim=16)
    owo = OwO(cfg).eval()
    b = small_batch()
    h, g = owo(b["name_emb"], b["parents"], b["offsets"], b["mask"])
    assert h.shape == (2, 5, 32) and g.shape == (2, 32)
    alone, g1 = owo(b["name_emb"][1:, :3], b["parents"][1:, :3], b["offsets"][1:, :3])
    torch.testing.assert_close(h[1, :3], alone[0], atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(g[1], g1[0], atol=1e-5, rtol=1e-5)


def test_pretext_losses_fall():
    torch.manual_seed(0)
    cfg = OwOConfig(dim=32, blocks=2, heads=4, edge_dim=16, name_mask_prob=0.0)
    owo, heads = OwO(cfg), PretextHeads(cfg)
    b = small_batch()
    opt = torch.optim.AdamW([*owo.parameters(), *heads.parameters()], lr=3e-3)
    first = None
    for _ in range(60):
        h, _ = owo(b["name_emb"], b["parents"], b["offsets"], b["mask"])
        losses = heads.losses(h, b)
        total = sum(losses.values())
        first = first if first is not None else {k: v.item() for k, v in losses.items()}
        opt.zero_grad()
        total.backward()
        opt.step()
    assert set(losses) == {"offset", "dist", "lca", "con"}
    for k, v in losses.items():
        assert v.item() < 0.5 * first[k], (k, first[k], v.item())
    # Switched off, an objective is gone.
    heads.cfg = OwOConfig(dim=32, blocks=2, heads=4, edge_dim=16, lca=False, con=False)
    assert set(heads.losses(h, b)) == {"offset", "dist"}


def test_pretext_loss_weights_scale_their_terms():
    cfg = OwOConfig(dim=32, blocks=2, heads=4, edge_dim=16, name_mask_prob=0.0)
    owo, heads = OwO(cfg), PretextHeads(cfg)
    b = small_batch()
    h, _ = owo(b["name_emb"], b["parents"], b["offsets"], b["mask"])
    torch.manual_seed(1)
    plain = heads.losses(h, b)
    heads.cfg = OwOConfig(
        dim=32, blocks=2, heads=4, edge_dim=16, geo_weight=10.0, lca_weight=2.0, con_weight=0.1
    )
    torch.manual_seed(1)  # the same random joint pairs
    weighted = heads.losses(h, b)
    for k, w in {"offset": 10.0, "dist": 10.0, "lca": 2.0, "con": 0.1}.items():
        torch.testing.assert_close(weighted[k], w * plain[k])
