"""tools/compare_kernels.py: the per-scene comparison of two runs and its exit status."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "compare_kernels.py"


def _results(folder: Path, shift_db: float) -> None:
    """A results.parquet of 4 scenes (shuffled) with rlsfi_2d_db moved by shift_db in one."""
    folder.mkdir()
    df = pd.DataFrame({"theta_int_deg": [90.0, 90.0, 73.3, 73.3],
                       "target_azimuth_deg": [0.0, 30.0, 0.0, 30.0],
                       "interferer_azimuth_deg": [15.0, 45.0, 15.0, 45.0],
                       "input_db": [6.5, 6.7, 6.9, 7.1], "rlsfi_2d_db": [11.0, 11.5, 12.0, 12.5]})
    df.loc[2, "rlsfi_2d_db"] += shift_db
    df.sample(frac=1.0, random_state=int(shift_db * 1e6) % 7).to_parquet(folder / "results.parquet")


def _compare(a, b, *extra):
    return subprocess.run([sys.executable, str(TOOL), "--compare", str(a), str(b), *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("shift_db, status", [(0.0, 0), (5e-5, 0), (2e-4, 1)])
def test_compare_finds_the_largest_difference_and_its_scene(tmp_path, shift_db, status):
    _results(tmp_path / "a", 0.0)
    _results(tmp_path / "b", shift_db)
    p = _compare(tmp_path / "a", tmp_path / "b")
    assert p.returncode == status, p.stderr
    first = next(line for line in p.stdout.splitlines() if line.lstrip().startswith("rlsfi_2d_db"))
    got = float(first.split()[1])
    assert got == pytest.approx(shift_db, abs=1e-12)
    if shift_db:                                   # the scene: theta 73.3, target 0, interferer 15
        assert first.split()[3:6] == ["73.3", "0", "15"], first
    assert ("ABOVE" in p.stdout) == (status == 1)


def test_bad_input_is_one_line_exit_2(tmp_path):
    _results(tmp_path / "a", 0.0)
    p = _compare(tmp_path / "a", tmp_path / "missing")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert "missing" in p.stderr and "results.parquet" in p.stderr
    p = _compare(tmp_path / "a", tmp_path / "a", "--atol-db", "-1")
    assert p.returncode == 2 and "--atol-db" in p.stderr
