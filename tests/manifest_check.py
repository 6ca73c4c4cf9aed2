"""Checks of a ``speech_manifest.csv`` against what a runner rendered (test helper).

:func:`rebuilt_dry` reads the utterances a manifest names back from the voices' files
and places them where it says, so a test can compare that signal with the runner's dry
signal: the manifest then says what was spoken, not what a second draw would say.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sim.signals.speech import active_rms, speech_files, utterance_samples
from sim.signals.speech_draw import MANIFEST_COLUMNS


def check_tiling(m: pd.DataFrame, duration_s: float) -> None:
    """Every (repetition, source)'s utterances lie back to back from 0 to ``duration_s``,
    each complete but the last, one voice per source."""
    assert list(m.columns) == list(MANIFEST_COLUMNS)
    for _, g in m.groupby(["repetition", "source"]):
        assert g.voice.nunique() == 1
        assert g.start_s.iloc[0] == 0.0
        assert g.end_s.iloc[-1] == pytest.approx(duration_s, abs=1e-6)
        assert np.allclose(g.start_s.to_numpy()[1:], g.end_s.to_numpy()[:-1], atol=1e-6)
        assert g.complete.iloc[:-1].all()


def rebuilt_dry(rows: pd.DataFrame, fs: int) -> np.ndarray:
    """The dry signal (unit active RMS) of one source's manifest rows, from the files."""
    files = {f"{p.parent.name}/{p.stem}": p for p in speech_files(rows.voice.iloc[0])}
    n = int(round(rows.end_s.iloc[-1] * fs))
    out = np.zeros(n)
    for r in rows.itertuples():
        a, b = int(round(r.start_s * fs)), int(round(r.end_s * fs))
        out[a:b] = utterance_samples(files[r.utterance], fs)[:b - a]
    return out / active_rms(out, fs)


def assert_same_signal(rebuilt: np.ndarray, rendered: np.ndarray) -> None:
    """``rendered`` (a runner's levelled dry signal) is ``rebuilt`` up to its level."""
    n = min(len(rebuilt), len(rendered))
    assert n > 0.99 * len(rebuilt)
    scale = np.dot(rendered[:n], rebuilt[:n]) / np.dot(rebuilt[:n], rebuilt[:n])
    np.testing.assert_allclose(rendered[:n], scale * rebuilt[:n], atol=1e-9 * abs(scale))
