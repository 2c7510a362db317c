#!/usr/bin/env python3
"""Fails on an import that goes up a layer (ARCHITECTURE.md "Layers").

Every top-level module of src/ has a layer; a module may name (`crate::X` anywhere in its
files, `use crate::{X, ...}` groups included) only modules of lower layers, or itself. The
binary (src/main.rs, src/cli/) is the top layer and reads the library as `uvu::`.

    python3 scripts/check_layers.py [SRC]     # SRC defaults to the repo's src/

Prints each violation as `FILE:LINE: LAYER module X imports LAYER module Y` and exits 1;
prints the layer table and exits 0 when there is none. Standard library only.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

# Lowest first. A module not listed here is an error: a new module needs a layer.
LAYERS: list[tuple[str, list[str]]] = [
    # The core types, in their own order.
    ("core: fsio", ["fsio"]),
    ("core: progress", ["progress"]),
    ("core: rotation", ["rotation"]),
    ("core: skeleton", ["skeleton"]),
    ("core: kinematics", ["kinematics"]),
    ("core: motion", ["motion"]),
    ("core: features", ["features"]),
    ("ingest", ["ingest"]),
    ("clean", ["clean"]),
    ("augment", ["augment"]),
    ("model", ["model"]),
    ("dataset", ["dataset"]),
    ("metrics", ["metrics"]),
    ("tokenize", ["tokenize"]),
    ("generate", ["generate"]),
    ("search", ["search"]),
    ("look", ["look"]),
    ("cli", ["main", "cli"]),
]
RANK = {m: (i, name) for i, (name, mods) in enumerate(LAYERS) for m in mods}

PATH = re.compile(r"\bcrate::([a-z_][a-z0-9_]*)")
GROUP = re.compile(r"\bcrate::\{")
LINE_COMMENT = re.compile(r"//.*")


def module_of(src: Path, file: Path) -> str:
    rel = file.relative_to(src).parts
    return rel[0].removesuffix(".rs")


def group_heads(text: str, start: int) -> list[str]:
    """The first identifier of each item of the `{...}` group opening at `start`."""
    depth, item, heads = 0, "", []
    for ch in text[start:]:
        if ch == "{":
            depth += 1
            if depth == 1:
                continue
        elif ch == "}":
            depth -= 1
            if depth == 0:
                heads.append(item)
                break
        if depth == 1 and ch == ",":
            heads.append(item)
            item = ""
        elif depth >= 1:
            item += ch
    names = (re.match(r"\s*([a-z_][a-z0-9_]*)", h) for h in heads)
    return [m.group(1) for m in names if m and m.group(1) != "self"]


def imports(text: str) -> list[tuple[int, str]]:
    """(line, module) for every module of the crate that `text` names."""
    code = "\n".join(LINE_COMMENT.sub("", line) for line in text.split("\n"))
    found = []
    for m in PATH.finditer(code):
        found.append((code.count("\n", 0, m.start()) + 1, m.group(1)))
    for m in GROUP.finditer(code):
        line = code.count("\n", 0, m.start()) + 1
        found.extend((line, head) for head in group_heads(code, m.end() - 1))
    return found


def check(src: Path) -> list[str]:
    problems = []
    for file in sorted(src.rglob("*.rs")):
        here = module_of(src, file)
        if here == "lib":
            continue
        if here not in RANK:
            problems.append(f"{file}: module {here} has no layer in scripts/check_layers.py")
            continue
        rank, layer = RANK[here]
        for line, there in imports(file.read_text()):
            if there == here or there not in RANK:
                continue
            their_rank, their_layer = RANK[there]
            if their_rank >= rank:
                problems.append(
                    f"{file}:{line}: {layer} module {here} imports {their_layer} module {there}"
                    " (a module may import only from the layers below it)"
                )
    return problems


def main() -> int:
    default = Path(__file__).resolve().parent.parent / "src"
    src = Path(sys.argv[1]) if len(sys.argv) > 1 else default
    problems = check(src)
    for p in problems:
        print(p)
    if problems:
        print(f"{len(problems)} upward imports")
        return 1
    print("layers, lowest first: " + " < ".join(name for name, _ in LAYERS) + ": no upward import")
    return 0


if __name__ == "__main__":
    sys.exit(main())
