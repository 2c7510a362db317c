"""Text labels for the evaluator, derived from a clip's raw_path (the dev build has no texts).

Sources used, and nothing else (a clip with no label does not enter the evaluator):
- Bandai Namco Research Motiondataset 1 and 2: file names are
  `dataset-N_CONTENT_STYLE_NNN` (e.g. `dataset-2_walk-turn-left_elderly_002`) ->
  "walk turn left, elderly" (content words, a comma, the style).
- CMU (the cgspeed/przestr conversion and other CMU copies named `SS_TT`): the trial
  description from ../shared/data/human/cmu/index/cmu_trial_descriptions_from_IClone-CMU-Mocap.csv
  (columns Subject, Trial #, Motion Description), e.g. 09_02 -> "run".
- Tencent Labrador: `dog_ACTION_NNN` -> "a dog ACTION" with walkrun -> "walk and run"
  (e.g. dog_jump_002 -> "a dog jump").
Not used: MANN dog (codes such as D1_ex03_KAN02_014 say nothing of the content), OpenCollar
pose names (mostly in-house names such as "nadu"), parser fixtures.
A clip's own `texts` column, when not empty, wins over all of these.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

CMU_INDEX = "human/cmu/index/cmu_trial_descriptions_from_IClone-CMU-Mocap.csv"

_BANDAI = re.compile(r"dataset-\d+_(?P<content>[a-z0-9-]+)_(?P<style>[a-z0-9-]+)_\d+$")
_CMU = re.compile(r"(?:^|_)(?P<subject>\d{1,3})_(?P<trial>\d{1,3})(?:_|$)")
_LABRADOR = re.compile(r"dog_(?P<action>[a-z]+(?:_[a-z]+)*?)_\d+$")


def read_cmu_index(path: Path) -> dict[tuple[int, int], str]:
    """(subject, trial) -> motion description, from the iClone CMU index CSV."""
    out: dict[tuple[int, int], str] = {}
    with open(path, newline="", encoding="utf-8", errors="replace") as f:
        for line, row in enumerate(csv.DictReader(f), start=2):
            try:
                key = (int(row["Subject"]), int(row["Trial #"]))
            except (KeyError, TypeError, ValueError) as e:
                raise ValueError(f"{path}: line {line}: no Subject/Trial # ({e})") from e
            desc = (row.get("Motion Description") or "").strip()
            if desc:
                out[key] = desc
    return out


def label(raw_path: str, cmu: dict[tuple[int, int], str]) -> str | None:
    """The label of a raw file (path relative to the corpus root), or None."""
    stem = Path(raw_path).stem
    parts = raw_path.split("/")
    if "bandai" in parts:
        m = _BANDAI.match(stem)
        if m:
            return f"{m['content'].replace('-', ' ')}, {m['style'].replace('-', ' ')}"
        return None
    if "labrador" in parts:
        m = _LABRADOR.match(stem)
        if m:
            action = m["action"].replace("quad_", "").replace("walkrun", "walk and run")
            return f"a dog {action.replace('_', ' ')}"
        return None
    if "cmu" in parts or stem.startswith("cmu_"):
        m = _CMU.search(stem)
        if m:
            return cmu.get((int(m["subject"]), int(m["trial"])))
    return None


def clip_label(texts: list[str], raw_path: str, cmu: dict[tuple[int, int], str]) -> str | None:
    """A clip's first text, else its raw_path label."""
    if texts:
        return texts[0]
    return label(raw_path, cmu)
