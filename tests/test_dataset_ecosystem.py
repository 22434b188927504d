"""Scene and label shards open with the ecosystem's default options (issue 10, "Readers"):
pyarrow.dataset, pandas (folder), polars and duckdb (globs), HuggingFace ``datasets`` (parquet builder)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from toolkit_fixtures import make_dataset

from grnfactory.dataset import layout
from grnfactory.labels import GRASP_TYPES, Outcome

N = {"train": 5, "val": 2, "test": 3}


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("eco") / "d"
    make_dataset(d, seed=3, n_scenes=N, shard_size=2)
    return d


def _counts(root: Path) -> tuple[int, int]:
    from grnfactory.dataset.reader import Dataset

    ds = Dataset(root)
    return ds.manifest.n_scenes, sum(e.rows for e in ds.label_entries("panda"))


def test_metadata_files_are_hidden_from_dataset_discovery(root):
    names = {p.name for p in root.rglob("*.json")}
    assert names == {"_manifest.json", "_generate.json"}  # DIR/ and labels/panda/ each have a _manifest.json
    assert all(layout.is_metadata_or_temporary(n) for n in names)


def test_pyarrow_dataset(root):
    import pyarrow.dataset as pds

    n_scenes, n_rows = _counts(root)
    assert pds.dataset(root / "scenes").count_rows() == n_scenes
    assert pds.dataset(root / "scenes" / "val").count_rows() == N["val"]
    t = pds.dataset(root / "labels" / "panda").to_table()
    assert t.num_rows == n_rows and "Top_outcomes" in t.column_names


def test_pandas_folders(root):
    import pandas as pd

    n_scenes, n_rows = _counts(root)
    assert len(pd.read_parquet(root / "scenes")) == n_scenes
    assert len(pd.read_parquet(root / "scenes" / "train")) == N["train"]
    df = pd.read_parquet(root / "labels" / "panda")
    assert len(df) == n_rows
    assert df["planning_time_s"].ge(0).all()


def test_polars_and_duckdb_globs(root):
    import duckdb
    import polars as pl

    n_scenes, n_rows = _counts(root)
    assert pl.read_parquet(str(root / "scenes" / "*" / "*.parquet")).height == n_scenes
    lab = pl.read_parquet(str(root / "labels" / "panda" / "*.parquet"))
    assert lab.height == n_rows
    con = duckdb.connect()
    assert con.execute(f"select count(*) from read_parquet('{root}/scenes/*/*.parquet')").fetchone()[0] == n_scenes
    q = f"select sum(len(Top_outcomes)) from read_parquet('{root}/labels/panda/*.parquet')"
    assert con.execute(q).fetchone()[0] == lab["Top_outcomes"].list.len().sum() > 0
    con.close()


def test_huggingface_datasets_loads_scenes_and_labels(root, tmp_path, monkeypatch):
    # local files only: never reach for the hub (CI has no network at run time)
    monkeypatch.setenv("HF_DATASETS_OFFLINE", "1")
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))
    import datasets

    n_scenes, n_rows = _counts(root)
    files = {s: sorted(str(p) for p in (root / "labels" / "panda").glob(f"labels-{s}-*.parquet")) for s in N}
    lab = datasets.load_dataset("parquet", data_files=files, cache_dir=str(tmp_path / "hf"))
    assert sum(lab[s].num_rows for s in N) == n_rows
    row = lab["train"][0]
    # outcomes are {key, value} lists whose keys are Outcome values
    assert all(kv["key"] in {o.value for o in Outcome} for g in GRASP_TYPES for kv in row[f"{g}_outcomes"])
    sc = datasets.load_dataset(
        "parquet", data_files=str(root / "scenes" / "*" / "*.parquet"), cache_dir=str(tmp_path / "hf2")
    )
    assert sc["train"].num_rows == n_scenes


def test_arrow_field_metadata(root):
    import pyarrow.parquet as pq

    from grnfactory.robots import get_robot

    s = pq.read_schema(layout.scene_shard_path(root, "train", 0))
    obj = s.field("objects").type.value_type
    pose = obj.field("abs_pose").metadata
    assert pose[b"unit"] == b"m, m, m, rad" and pose[b"order"].startswith(b"x, y, z, yaw")
    assert b"robot base frame" in pose[b"frame"] and obj.field("dimensions").metadata[b"unit"] == b"m"
    lab = pq.read_schema(layout.label_shard_path(root, "panda", "train", 0))
    assert lab.field("planning_time_s").metadata[b"unit"] == b"s"
    traj = lab.field("trajectory").metadata
    assert json.loads(traj[b"joint_names"]) == list(get_robot("panda").joint_names)
    assert b"rad" in traj[b"unit"]
