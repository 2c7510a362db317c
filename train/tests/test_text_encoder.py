"""The exported text encoder (ONNX + tokenizer.json) against sentence-transformers."""

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from tokenizers import Tokenizer

from necro import text_encoder

TEXTS = [
    "LeftUpperArm",
    "Hips",
    "walk turn left, elderly",
    "a dog jump",
    "playground - climb, hang, swing " * 40,  # longer than max_seq_length: truncated
]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("text-encoder")
    text_encoder.export(out)
    return out


def test_onnx_matches_sentence_transformers(exported):
    tok = Tokenizer.from_file(str(exported / "tokenizer.json"))
    enc = tok.encode_batch(TEXTS)
    ids = np.array([e.ids for e in enc], dtype=np.int64)
    mask = np.array([e.attention_mask for e in enc], dtype=np.int64)
    assert ids.shape[1] == 256  # truncated to max_seq_length, padded to the longest
    assert (exported / text_encoder.WEIGHTS).stat().st_size > 80e6  # the weights, apart
    graph = onnx.load(str(exported / "model.onnx"), load_external_data=False).graph
    fused = {n.op_type for n in graph.node if n.domain == "com.microsoft"}
    assert {"FusedMatMul", "BiasGelu"} <= fused  # ONNX Runtime's fusions, made at export
    sess = ort.InferenceSession(str(exported / "model.onnx"), providers=["CPUExecutionProvider"])
    got = sess.run(["embedding"], {"input_ids": ids, "attention_mask": mask})[0]
    want = text_encoder.encode(TEXTS)
    assert got.shape == (len(TEXTS), 384)
    assert np.abs(got - want).max() <= 1e-4
    # One at a time (no padding) gives the same vectors as in a padded batch.
    one = tok.encode(TEXTS[0])
    single = sess.run(
        ["embedding"],
        {
            "input_ids": np.array([one.ids], dtype=np.int64),
            "attention_mask": np.array([one.attention_mask], dtype=np.int64),
        },
    )[0]
    assert np.abs(single[0] - want[0]).max() <= 1e-4


def test_embedding_cache_round_trip(tmp_path):
    cache = text_encoder.EmbeddingCache(tmp_path / "names.npz")
    a = cache.get(["Hips", "Head", "Hips"])
    again = text_encoder.EmbeddingCache(tmp_path / "names.npz")
    assert set(again.table) == {"Hips", "Head"}
    np.testing.assert_array_equal(again.get(["Hips", "Head", "Hips"]), a)
    assert not np.allclose(a[0], a[1])
