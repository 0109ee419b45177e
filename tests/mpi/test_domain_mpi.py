"""core/domain.py and core/comm.py on 2 and 4 ranks (mpiexec from pytest; 4 is
oversubscribed on this 2-core machine)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

pytestmark = pytest.mark.mpi


def mpiexec():
    exe = shutil.which("mpiexec")
    if exe is None:
        pytest.skip("no mpiexec (pip install mpich)")
    return exe


@pytest.mark.parametrize("ranks", [2, 4])
def test_decomposition_migration_and_halos_on_several_ranks(ranks, tmp_path):
    out = tmp_path / "result.json"
    proc = subprocess.run([mpiexec(), "-n", str(ranks), sys.executable, str(HERE / "_domain_ranks.py"),
                           str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(out.read_text())
    assert result["size"] == ranks
    for per_rank in result["ranks"]:
        for case in per_rank:
            where = f"{case['dim']}D periodic={case['periodic']} rank {case['rank']}"
            assert case["ids_once"], where  # every particle owned by exactly one rank
            assert case["halo_exact"], where  # the halo is exactly the off-rank neighbours
            assert case["halo_x_right"], where
            assert case["received"] == case["halo"], where
            assert case["sum_same_everywhere"], where  # rank-ordered float sums: bitwise
            assert case["covers_same_h"] and not case["covers_grown_h"], where
    for c in range(len(result["ranks"][0])):
        counts = [per_rank[c]["owned"] for per_rank in result["ranks"]]
        # equal work (1 per particle): every rank within one particle of n / ranks
        assert max(counts) - min(counts) <= 1, counts
