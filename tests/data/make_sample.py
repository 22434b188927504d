"""Write tests/data/panda-3d-4-sample: the first 50 test scenes of a labelled panda-3d-4 dataset.

    PYTHONPATH=. python tests/data/make_sample.py /work/data/p4 tests/data/panda-3d-4-sample

Copies the scene and ``panda`` label rows of the first 50 test scenes unchanged into one scene
shard and one label shard, and writes ``sample.json`` (source, the sha256 of the source manifests,
the scene ids, the annotator). The shipped-model test evaluates on it (tests/test_learn_shipped.py).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

from grnfactory.dataset import layout
from grnfactory.dataset.labels_io import iter_annotations, write_label_shard
from grnfactory.dataset.scenes_io import iter_scenes, write_scene_shard

N = 50


def main(src: Path, dst: Path, annotator: str) -> None:
    scenes = []
    for s in iter_scenes(src, "test"):
        scenes.append(s)
        if len(scenes) == N:
            break
    ids = {s.scene_id for s in scenes}
    rows = [a for a in iter_annotations(src, "panda", "test") if a.scene_id in ids]
    write_scene_shard(layout.scene_shard_path(dst, "test", 0), scenes)
    write_label_shard(layout.label_shard_path(dst, "panda", "test", 0), rows)

    def sha(p: Path) -> str:
        return hashlib.sha256(p.read_bytes()).hexdigest()

    meta = {
        "source": str(src),
        "source_manifest_sha256": sha(layout.manifest_path(src)),
        "source_labels_manifest_sha256": sha(layout.labels_manifest_path(src, "panda")),
        "recipe": json.loads(layout.manifest_path(src).read_text()).get("recipe_name"),
        "split": "test",
        "scenes": [s.scene_id for s in scenes],
        "label_rows": len(rows),
        "annotator": annotator,
    }
    (dst / "sample.json").write_text(json.dumps(meta, indent=2) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3] if len(sys.argv) > 3 else "v1 (commit 251fb60)")
