"""Report files that stay byte-identical on another machine.

The committed reports under ``reports/`` are the output of ``make run``. On another CPU
(another OpenBLAS kernel: FMA or not, another summation order) the scores move by
rounding: between the Haswell and SandyBridge kernels at most 1.2e-5 dB in the full
study and 4.9e-5 dB in the quick one (fwSegSNR of one scene;
``tools/compare_kernels.py --compare``), and a value printed to four decimals then flips
at a rounding boundary: a fresh clone came back with changed files (the quick study on
the second kernel into a fresh folder: nine, among them ``fwsegsnr.csv``, ``results.csv``,
``results.parquet``, ``run_info.json`` and four FLACs, each with one or two samples one
step apart) although nothing changed.

So a report file is rewritten only when one of its values differs from the file already
there by more than :data:`PORTABILITY_BOUND` (in each value's own unit: dB for the
scores, degrees, seconds; the bound ``tools/compare_kernels.py`` holds the kernels to):

* text (CSV, Markdown, JSON, HTML; :func:`write_text`, :func:`write_csv`): every
  character outside the numbers must be the same, and every number must agree within the
  bound *as printed*: a number printed with ``d`` decimals stands for an interval of
  width ``10**-d``, and two numbers agree when their intervals lie within the bound of
  each other (so 6.3612 and 6.3613 agree, 6.3612 and 6.3616 do not);
* Parquet (:func:`write_parquet`): the same columns, types and non-float values, every
  float within the bound at full precision;
* 16-bit audio (:func:`write_pcm16`): the same rate and length, every sample within
  :data:`AUDIO_BOUND_LSB` (a scale of 1e-6, far above the rounding of the scores, moves
  a sample by at most one step of the 16-bit grid, where rounding flips).

Every writer returns True when it wrote the file, False when it kept the one there. A
first run (no file) always writes; a real change beyond the bound always rewrites.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np

__all__ = ["PORTABILITY_BOUND", "AUDIO_BOUND_LSB", "texts_agree", "write_text",
           "write_csv", "write_parquet", "write_pcm16"]

#: Largest difference between two machines' values that is no change (absolute, in the
#: values' own units; measured between OpenBLAS kernels: 1.2e-5 dB full study, 4.9e-5
#: dB quick study of 8 repetitions, docs/measurements.md).
PORTABILITY_BOUND = 1e-4
#: Largest difference of a 16-bit sample (in steps of the grid) that is no change.
AUDIO_BOUND_LSB = 1

_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def _quantum(token: str) -> float:
    """Half the width of the interval a printed number stands for (0 for an integer)."""
    mant, _, exp = token.lower().partition("e")
    if "." not in mant:
        return 0.0
    decimals = len(mant.split(".", 1)[1])
    return 0.5 * 10.0 ** (-decimals + (int(exp) if exp else 0))


def texts_agree(old: str, new: str, bound: float = PORTABILITY_BOUND) -> bool:
    """Whether two texts differ only by numbers within ``bound`` of each other, as
    printed (see the module docstring)."""
    if old == new:
        return True
    a, b = _NUMBER.split(old), _NUMBER.split(new)
    if a != b:                         # the text around the numbers (and their count)
        return False
    for x, y in zip(_NUMBER.findall(old), _NUMBER.findall(new)):
        if x == y:
            continue
        fx, fy = float(x), float(y)
        if not (math.isfinite(fx) and math.isfinite(fy)):
            return False
        if abs(fx - fy) > bound + _quantum(x) + _quantum(y):
            return False
    return True


def _replace(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file (never half a file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def write_text(path, text: str, bound: float = PORTABILITY_BOUND) -> bool:
    """Write ``text`` (UTF-8) unless the file there agrees within ``bound``."""
    path = Path(path)
    try:
        old = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        old = None
    if old is not None and texts_agree(old, text, bound):
        return False
    _replace(path, text.encode("utf-8"))
    return True


def write_csv(df, path, bound: float = PORTABILITY_BOUND, **to_csv) -> bool:
    """``df.to_csv(path, **to_csv)`` unless the file there agrees within ``bound``."""
    return write_text(path, df.to_csv(None, **to_csv), bound)


def _frames_agree(old, new, bound: float) -> bool:
    from pandas.api.types import is_float_dtype

    if list(old.columns) != list(new.columns) or old.shape != new.shape:
        return False
    for c in new.columns:
        a, b = old[c], new[c]
        if str(a.dtype) != str(b.dtype):
            return False
        if is_float_dtype(b.dtype):
            x, y = a.to_numpy(float), b.to_numpy(float)
            if not np.array_equal(np.isnan(x), np.isnan(y)):
                return False
            ok = ~np.isnan(x)
            if np.any(np.abs(x[ok] - y[ok]) > bound):
                return False
        elif not a.equals(b):
            return False
    return True


def write_parquet(df, path, bound: float = PORTABILITY_BOUND, **to_parquet) -> bool:
    """``df.to_parquet(path, **to_parquet)`` unless the file there holds the same table
    within ``bound`` (compared as both read back, so types match)."""
    import pandas as pd

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    df.to_parquet(tmp, **to_parquet)
    if path.is_file():
        try:
            old = pd.read_parquet(path)
        except Exception:  # noqa: BLE001 -- unreadable: rewritten
            old = None
        if old is not None and _frames_agree(old, pd.read_parquet(tmp), bound):
            tmp.unlink()
            return False
    tmp.replace(path)
    return True


def write_pcm16(path, samples: np.ndarray, fs: int, bound_lsb: int = AUDIO_BOUND_LSB) -> bool:
    """Write int16 ``samples`` (1-D) as 16-bit PCM (``.wav`` or ``.flac``) unless the
    file there has the same rate and length and every sample within ``bound_lsb``."""
    import soundfile as sf

    path = Path(path)
    y = np.asarray(samples)
    if y.dtype != np.int16:
        raise TypeError(f"{path}: write_pcm16 takes int16 samples, got {y.dtype}")
    if path.is_file():
        try:
            old, old_fs = sf.read(path, dtype="int16", always_2d=False)
        except (RuntimeError, OSError, sf.LibsndfileError):
            old, old_fs = None, None
        if (old is not None and old_fs == int(fs) and old.shape == y.shape
                and int(np.max(np.abs(old.astype(np.int32) - y.astype(np.int32)),
                               initial=0)) <= bound_lsb):
            return False
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    sf.write(tmp, y, int(fs), subtype="PCM_16")
    tmp.replace(path)
    return True
