"""The joint-set kernels (robots._joint_kernels) against the numpy expressions they replaced in
annotate.straight: equal arrays, ties included (values on a coarse grid make many)."""

from __future__ import annotations

import numpy as np
import pytest

from grnfactory.robots._joint_kernels import max_abs_diff, near_any, nearest_max_abs_diff, nearest_sources


def _sets(rng: np.random.Generator, ka: int, kb: int, dof: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.round(rng.uniform(-0.3, 0.3, (ka, dof)), 2)  # a 0.01 grid: many equal jumps
    b = np.round(rng.uniform(-0.3, 0.3, (kb, dof)), 2)
    return a, b


@pytest.mark.parametrize("dof", [7, 8])
def test_max_abs_diff_and_nearest(dof: int) -> None:
    rng = np.random.default_rng(dof)
    for ka, kb in ((1, 1), (5, 40), (60, 3), (200, 150)):
        a, b = _sets(rng, ka, kb, dof)
        ref = np.max(np.abs(a[:, None, :] - b[None, :, :]), axis=2)
        np.testing.assert_array_equal(max_abs_diff(a, b), ref)
        np.testing.assert_array_equal(nearest_max_abs_diff(a, b), ref.min(axis=1))
        for thr in (0.0, 0.1, 0.2, 0.25):  # 0.1 and 0.2 lie on the grid: ties at the threshold
            np.testing.assert_array_equal(near_any(a, b, thr), (ref <= thr).any(axis=0))
            np.testing.assert_array_equal(near_any(b, a, thr), (ref <= thr).any(axis=1))


def test_nearest_sources_matches_numpy_round() -> None:
    rng = np.random.default_rng(0)
    n_tgt = 0
    for _ in range(200):
        ka, kb = int(rng.integers(1, 40)), int(rng.integers(1, 40))
        a, b = _sets(rng, ka, kb, 7)
        jump = max_abs_diff(a, b)
        near = (jump <= 0.45) & (rng.random(ka) < 0.8)[:, None] & (rng.random((ka, kb)) < 0.7)
        nf, na, free_r = rng.random(kb) < 0.3, rng.random(kb) < 0.5, rng.random(ka) < 0.6
        cand = near & ~nf[None, :]
        cand &= free_r[:, None] | ~na[None, :]
        j1 = np.where(cand, jump, np.inf)
        src_ref = np.argmin(j1, axis=0)
        tgt_ref = np.flatnonzero(np.isfinite(j1[src_ref, np.arange(kb)]))
        src, tgt = nearest_sources(jump, near, nf, na, free_r)
        np.testing.assert_array_equal(tgt, tgt_ref)
        np.testing.assert_array_equal(src[tgt], src_ref[tgt_ref])
        n_tgt += len(tgt)
    assert n_tgt > 500
