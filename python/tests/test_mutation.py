"""Mutants of real BVH files through the binding: each reads to a Motion or raises
uvu.Error naming a line and column inside the file (as tests/mutation.rs asks of the Rust
reader); never another exception, a panic or a crash of the interpreter."""

import random
import re

import pytest

import uvu

LOCATED = re.compile(r": line (\d+), column (\d+): ")


def mutants(text: bytes, rng: random.Random):
    """Truncations, corrupted bytes, deleted and duplicated lines."""
    n = len(text)
    for cut in sorted({rng.randrange(n) for _ in range(12)} | {0, 1, n // 2, n - 1}):
        yield f"cut at {cut}", text[:cut]
    junk = b"{}x-.e9+\n\r\t 0#:"
    for _ in range(16):
        at = rng.randrange(n)
        yield f"byte {at}", text[:at] + bytes([rng.choice(junk)]) + text[at + 1 :]
    lines = text.split(b"\n")
    for _ in range(6):
        k = rng.randrange(len(lines))
        yield f"no line {k + 1}", b"\n".join(lines[:k] + lines[k + 1 :])
        yield f"line {k + 1} twice", b"\n".join(lines[: k + 1] + lines[k:])


def test_mutants_read_or_raise_an_error_at_a_line_and_column(corpus_files, tmp_path):
    files = [p for p in corpus_files if p.suffix.lower() == ".bvh" and p.stat().st_size < 200_000]
    files = [p for i, p in enumerate(files) if "fixtures" in str(p) or i % 8 == 0]
    if not files:
        pytest.skip("SKIPPED: no BVH files under 200 KB in the corpus")
    rng = random.Random(7)
    path = tmp_path / "mutant.bvh"
    read = raised = 0
    for f in files:
        for name, data in mutants(f.read_bytes(), rng):
            path.write_bytes(data)
            try:
                uvu.read(path)
                read += 1
            except uvu.Error as e:
                raised += 1
                located = LOCATED.search(str(e))
                assert located, f"{f} ({name}): {e}"
                line = int(located.group(1))
                lines = data.count(b"\n") + data.count(b"\r") - data.count(b"\r\n") + 1
                assert 1 <= line <= lines, f"{f} ({name}): line {line} of {lines}"
    assert read > 0 and raised > 0, (read, raised)
