"""Tests of sim.metrics: fwSegSNR (against a loop transcription of comp_fwseg.m),
SI-SDR, and sanity checks of the PESQ / STOI wrappers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.fft

from sim.metrics import (
    FwSegSnrReference,
    SiSdrReference,
    fwsegsnr,
    fwsegsnr_frames,
    pesq_wb,
    si_sdr,
    stoi,
)
from sim.metrics import fwseg as metrics

EPS = np.finfo(float).eps  # MATLAB eps


# ---------------------------------------------------------------------------
# Deliberately simple, loop-based transcription of Loizou's comp_fwseg.m
# (MATLAB indices shifted to 0-based; one frame and one band at a time).
# ---------------------------------------------------------------------------
CENT_FREQ = [50.0000, 120.000, 190.000, 260.000, 330.000, 400.000, 470.000,
             540.000, 617.372, 703.378, 798.717, 904.128, 1020.38, 1148.30,
             1288.72, 1442.54, 1610.70, 1794.16, 1993.93, 2211.08, 2446.71,
             2701.97, 2978.04, 3276.17, 3597.63]
BANDWIDTH = [70.0000, 70.0000, 70.0000, 70.0000, 70.0000, 70.0000, 70.0000,
             77.3724, 86.0056, 95.3398, 105.411, 116.256, 127.914, 140.423,
             153.823, 168.154, 183.457, 199.776, 217.153, 235.631, 255.255,
             276.072, 298.126, 321.465, 346.136]


def matlab_crit_filter(sample_rate):
    winlength = math.floor(30 * sample_rate / 1000 + 0.5)      # MATLAB round
    n_fft = 2 ** math.ceil(math.log2(2 * winlength))           # 2^nextpow2
    n_fftby2 = n_fft // 2
    max_freq = sample_rate / 2
    min_factor = math.exp(-30.0 / (2.0 * 2.303))
    crit = np.zeros((25, n_fftby2))
    for i in range(25):
        f0 = (CENT_FREQ[i] / max_freq) * n_fftby2
        bw = (BANDWIDTH[i] / max_freq) * n_fftby2
        norm_factor = math.log(BANDWIDTH[0]) - math.log(BANDWIDTH[i])
        for j in range(n_fftby2):
            v = math.exp(-11 * ((j - math.floor(f0)) / bw) ** 2 + norm_factor)
            crit[i, j] = v if v > min_factor else 0.0
    return crit


def matlab_max(a, b):
    """MATLAB max(a, b) of scalars: NaN is ignored."""
    return b if math.isnan(a) else a if math.isnan(b) else max(a, b)


def matlab_min(a, b):
    return b if math.isnan(a) else a if math.isnan(b) else min(a, b)


def matlab_fwseg(clean, processed, sample_rate, return_frames=False):
    n = min(len(clean), len(processed))
    clean_speech = np.asarray(clean, float)[:n] + EPS
    processed_speech = np.asarray(processed, float)[:n] + EPS
    winlength = math.floor(30 * sample_rate / 1000 + 0.5)
    skiprate = math.floor(winlength / 4)
    n_fft = 2 ** math.ceil(math.log2(2 * winlength))
    n_fftby2 = n_fft // 2
    gamma = 0.2
    crit_filter = matlab_crit_filter(sample_rate)
    num_frames = n / skiprate - (winlength / skiprate)
    window = np.array([0.5 * (1 - math.cos(2 * math.pi * k / (winlength + 1)))
                       for k in range(1, winlength + 1)])
    distortion = []
    start = 0
    frame_count = 1
    while frame_count <= num_frames:                            # for 1:num_frames
        clean_frame = clean_speech[start:start + winlength] * window
        processed_frame = processed_speech[start:start + winlength] * window
        clean_spec = np.abs(np.fft.fft(clean_frame, n_fft))
        processed_spec = np.abs(np.fft.fft(processed_frame, n_fft))
        clean_spec = clean_spec / np.sum(clean_spec[:n_fftby2])
        processed_spec = processed_spec / np.sum(processed_spec[:n_fftby2])
        num = 0.0
        den = 0.0
        for i in range(25):
            ce = np.sum(clean_spec[:n_fftby2] * crit_filter[i])
            pe = np.sum(processed_spec[:n_fftby2] * crit_filter[i])
            err = max((ce - pe) ** 2, EPS)
            w = ce ** gamma
            ratio = ce ** 2 / err
            snr_log = 10 * math.log10(ratio) if ratio > 0 else -math.inf
            num += w * snr_log if w != 0 else math.nan         # 0*(-Inf) = NaN
            den += w
        fw = num / den
        distortion.append(matlab_min(matlab_max(fw, -10.0), 35.0))
        start += skiprate
        frame_count += 1
    d = np.array(distortion)
    return d if return_frames else float(np.mean(d))


# ---------------------------------------------------------------------------
# test signals
# ---------------------------------------------------------------------------
def speech_like(fs, seconds, f0=130.0, seed=0):
    """Harmonic tone with vibrato and a 4 Hz syllabic envelope (wav scale)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * fs)) / fs
    phase = 2 * np.pi * f0 * (t + 0.05 / (2 * np.pi * 0.7) * np.sin(2 * np.pi * 0.7 * t))
    x = np.zeros_like(t)
    for k in range(1, int(min(4000, fs / 2 - 200) // f0)):
        formant = np.exp(-0.5 * ((k * f0 - 500) / 300) ** 2) + 0.5 * np.exp(
            -0.5 * ((k * f0 - 1500) / 400) ** 2) + 0.05
        x += formant * np.sin(k * phase + rng.uniform(0, 2 * np.pi))
    env = (0.5 * (1 + np.sin(2 * np.pi * 4 * t - np.pi / 2))) ** 2
    x = x * env
    return 0.3 * x / np.max(np.abs(x))


def add_white_noise(x, snr_db, seed=1):
    n = np.random.default_rng(seed).standard_normal(x.size)
    n *= np.sqrt(np.mean(x ** 2) / np.mean(n ** 2)) * 10 ** (-snr_db / 20)
    return x + n


FS = 16000


@pytest.fixture(scope="module")
def clean():
    return speech_like(FS, 2.0)


# ---------------------------------------------------------------------------
# fwSegSNR: independent check against the loop transcription
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("fs", [16000, 8000])
@pytest.mark.parametrize("seed", [0, 1])
def test_fwsegsnr_matches_loop_transcription(fs, seed):
    rng = np.random.default_rng(seed)
    n = int(0.8 * fs) + int(rng.integers(0, 200))    # non-integer frame counts
    x = rng.standard_normal(n) * 0.1
    # processed: coloured, partly correlated, different length (truncation)
    y = 0.7 * np.convolve(x, [1.0, -0.5, 0.2], mode="same") \
        + 0.05 * rng.standard_normal(n)
    y = np.concatenate([y, rng.standard_normal(37)])
    ref_frames = matlab_fwseg(x, y, fs, return_frames=True)
    frames = fwsegsnr_frames(x, y, fs)
    assert frames.shape == ref_frames.shape
    np.testing.assert_allclose(frames, ref_frames, rtol=0, atol=1e-9)
    assert abs(fwsegsnr(x, y, fs) - matlab_fwseg(x, y, fs)) < 1e-9
    # the check is non-trivial: frames are spread, not all clamped
    assert np.ptp(frames) > 1 and np.all(frames > -10) and np.all(frames < 35)


def test_fwsegsnr_matches_loop_transcription_speech_like(clean):
    y = add_white_noise(clean, 5.0)
    np.testing.assert_allclose(fwsegsnr_frames(clean, y, FS),
                               matlab_fwseg(clean, y, FS, return_frames=True),
                               rtol=0, atol=1e-9)


def test_low_fs_bands_above_nyquist_follow_matlab_nan_semantics():
    # At fs = 6 kHz the two top filters (3276, 3598 Hz) lie wholly above
    # Nyquist and are all-zero: their band energy is 0, W*SNR = 0*(-Inf) = NaN,
    # every frame is NaN and MATLAB's max(NaN, -10) = -10. The reference
    # therefore returns -10 dB for any input; reproduced, with a warning.
    fs = 6000
    rng = np.random.default_rng(0)
    x = rng.standard_normal(fs // 2)
    y = x + 0.1 * rng.standard_normal(x.size)
    with pytest.warns(RuntimeWarning, match="Nyquist"):
        frames = fwsegsnr_frames(x, y, fs)
    np.testing.assert_array_equal(frames, matlab_fwseg(x, y, fs, return_frames=True))
    assert np.all(frames == -10.0)


def test_chunking_does_not_change_result(clean, monkeypatch):
    y = add_white_noise(clean, 10.0)
    full = fwsegsnr_frames(clean, y, FS)
    monkeypatch.setattr(metrics, "_CHUNK_FRAMES", 7)
    np.testing.assert_allclose(fwsegsnr_frames(clean, y, FS), full, rtol=0, atol=1e-12)


def test_analysis_parameters():
    p16 = metrics.fwsegsnr_params(16000)
    assert (p16["winlength"], p16["skiprate"], p16["n_fft"], p16["n_fftby2"]) == (480, 120, 1024, 512)
    p8 = metrics.fwsegsnr_params(8000)
    assert (p8["winlength"], p8["skiprate"], p8["n_fft"]) == (240, 60, 512)
    # MATLAB round (half away from zero): 30*22050/1000 = 661.5 -> 662
    assert metrics.fwsegsnr_params(22050)["winlength"] == 662
    np.testing.assert_allclose(p16["crit_filter"], matlab_crit_filter(16000), rtol=1e-15, atol=0)
    assert np.array_equal(p16["crit_filter"] > 0, matlab_crit_filter(16000) > 0)


def test_frame_count_follows_matlab_loop():
    # num_frames = L/skip - win/skip; "for 1:num_frames" -> floor. With
    # L = win + k*skip there are k+1 complete frames, the reference uses k.
    rng = np.random.default_rng(3)
    for k in (1, 5, 12):
        n = 480 + k * 120
        x = rng.standard_normal(n)
        assert fwsegsnr_frames(x, x + 0.1 * rng.standard_normal(n), FS).size == k
        if k > 1:                                    # one sample less: one frame less
            assert fwsegsnr_frames(x[:-1], x[:-1], FS).size == k - 1
    with pytest.raises(ValueError, match="too short"):
        fwsegsnr(np.ones(599), np.ones(599), FS)   # 599/120 - 4 < 1


# ---------------------------------------------------------------------------
# fwSegSNR: properties of the definition
# ---------------------------------------------------------------------------
def test_identical_signals_give_ceiling(clean):
    assert fwsegsnr(clean, clean, FS) == 35.0
    assert np.all(fwsegsnr_frames(clean, clean, FS) == 35.0)


def test_inverted_polarity_gives_ceiling(clean):
    # Magnitude spectra do not see the sign: |FFT(-x)| = |FFT(x)|, so the
    # inverted signal is indistinguishable from the clean one -> 35 dB (the
    # ceiling), not the floor the issue text guessed.
    assert fwsegsnr(clean, -clean, FS) == pytest.approx(35.0, abs=1e-12)


def test_silent_processed_signal(clean):
    # Derivation: the reference adds eps to both signals, so "silence" is a
    # DC offset of eps. Its unit-area magnitude spectrum is that of the window
    # alone, P(k) = |FFT(window)|/sum, concentrated at DC: band 1 (50 Hz) gets
    # ~0.24 of the area, bands >= 5 get < 2e-4. For those bands
    # X - P ~ X, so SNR_j = 10 log10(X^2/(X-P)^2) ~ 0 dB; only the lowest bands
    # are strongly negative, weighted by X_j^0.2. The result is a small
    # negative number, not the -10 dB floor.
    silent = np.zeros_like(clean)
    value = fwsegsnr(clean, silent, FS)
    assert -3.0 < value < 0.0
    # independent of the "silence" level: any constant (DC) output is the same
    assert fwsegsnr(clean, np.full_like(clean, 0.25), FS) == pytest.approx(value, abs=1e-9)
    # explicit prediction from the window spectrum and the clean band energies
    p = metrics.fwsegsnr_params(FS)
    win_spec = np.abs(np.fft.fft(p["window"], p["n_fft"]))[:p["n_fftby2"]]
    P = p["crit_filter"] @ (win_spec / win_spec.sum())
    X = FwSegSnrReference(clean, FS).band_energies
    W = X ** 0.2
    snr = 10 * np.log10(X ** 2 / np.maximum((X - P) ** 2, EPS))
    predicted = np.clip((W * snr).sum(1) / W.sum(1), -10, 35).mean()
    assert value == pytest.approx(predicted, abs=1e-6)
    # and bands 5..25 contribute almost nothing (SNR_j ~ 0 dB there)
    assert np.mean(np.abs(snr[:, 4:])) < 0.05 and np.max(np.abs(snr[:, 4:])) < 1.0
    assert np.mean(snr[:, 0]) < -20.0                # the 50 Hz band: strongly negative


def test_decreasing_with_noise(clean):
    values = [fwsegsnr(clean, add_white_noise(clean, snr), FS)
              for snr in (40, 30, 20, 10, 0, -10)]
    assert all(a > b for a, b in zip(values, values[1:])), values
    assert values[0] < 35.0


@pytest.mark.parametrize("gain", [1e-3, 0.5, 7.0])
def test_invariant_to_processed_gain(clean, gain):
    # Each frame spectrum is normalised to unit area, so the overall gain of
    # the processed signal cancels (up to the negligible eps offset).
    y = add_white_noise(clean, 5.0)
    assert fwsegsnr(clean, gain * y, FS) == pytest.approx(fwsegsnr(clean, y, FS), abs=1e-6)
    assert fwsegsnr(gain * clean, y, FS) == pytest.approx(fwsegsnr(clean, y, FS), abs=1e-6)


def test_reference_with_silent_half(clean):
    # No VAD in the definition: frames where the reference is silent are
    # scored too. There the "clean spectrum" is the eps-DC window spectrum.
    ref = clean.copy()
    half = ref.size // 2
    ref[half:] = 0.0
    p = metrics.fwsegsnr_params(FS)
    first_silent = -(-half // p["skiprate"])          # first frame fully in the silence
    # (a) processed silent there too -> both spectra identical -> ceiling
    fr_same = fwsegsnr_frames(ref, ref, FS)
    assert np.all(fr_same == 35.0)
    # (b) a faint residual (-60 dB re the speech) in the silent half drives
    #     those frames to the -10 dB floor and pulls the mean down a lot
    y = ref + 1e-3 * np.random.default_rng(5).standard_normal(ref.size) * np.std(clean)
    fr = fwsegsnr_frames(ref, y, FS)
    assert np.all(fr[first_silent:] == -10.0)
    speech_part = fr[:half // p["skiprate"] - 4].mean()
    assert speech_part > 25.0
    assert fr.mean() < 0.5 * (speech_part - 10) + 1.0
    np.testing.assert_allclose(fr, matlab_fwseg(ref, y, FS, return_frames=True), atol=1e-9)


def test_truncation_to_common_length(clean):
    y = add_white_noise(clean, 10.0)
    longer = np.concatenate([y, np.ones(1000)])
    assert fwsegsnr(clean, longer, FS) == fwsegsnr(clean, y, FS)
    assert fwsegsnr(clean[:-500], y, FS) == fwsegsnr(clean[:-500], y[:-500], FS)


def test_reference_object_reuse(clean):
    ref = FwSegSnrReference(clean, FS)
    for snr in (20.0, 0.0):
        y = add_white_noise(clean, snr)
        assert ref.score(y) == fwsegsnr(clean, y, FS)
    short = add_white_noise(clean, 10.0)[: clean.size // 2]
    assert ref.score(short) == pytest.approx(fwsegsnr(clean, short, FS), abs=1e-12)
    np.testing.assert_array_equal(ref.score_frames(short), fwsegsnr_frames(clean, short, FS))


@pytest.mark.parametrize("bad", [
    dict(reference=np.zeros((2, 1000)), processed=np.zeros(1000), fs=FS),
    dict(reference=np.zeros(0), processed=np.zeros(1000), fs=FS),
    dict(reference=np.zeros(1000), processed=np.zeros(0), fs=FS),
    dict(reference=np.zeros(4000), processed=np.zeros(4000), fs=0),
    dict(reference=np.zeros(4000), processed=np.zeros(4000), fs=-16000),
    dict(reference=np.full(4000, np.nan), processed=np.zeros(4000), fs=FS),
])
def test_fwsegsnr_bad_input(bad):
    with pytest.raises(ValueError):
        fwsegsnr(**bad)


# ---------------------------------------------------------------------------
# SI-SDR
# ---------------------------------------------------------------------------
def _orthogonal_pair(n, ratio_db, seed=0):
    rng = np.random.default_rng(seed)
    s = rng.standard_normal(n)
    s -= s.mean()
    e = rng.standard_normal(n)
    e -= e.mean()
    e -= (e @ s) / (s @ s) * s                       # orthogonal, still zero-mean
    e *= np.sqrt((s @ s) / (e @ e) * 10 ** (-ratio_db / 10))
    return s, e


@pytest.mark.parametrize("ratio_db", [-5.0, 0.0, 12.5, 30.0])
def test_si_sdr_exact_for_orthogonal_noise(ratio_db):
    s, e = _orthogonal_pair(4001, ratio_db)
    assert si_sdr(s, s + e) == pytest.approx(ratio_db, abs=1e-9)


def test_si_sdr_scale_and_offset_invariance():
    s, e = _orthogonal_pair(3000, 7.0, seed=2)
    base = si_sdr(s, s + e)
    assert si_sdr(s, 0.01 * (s + e)) == pytest.approx(base, abs=1e-9)
    assert si_sdr(s, -3.0 * (s + e)) == pytest.approx(base, abs=1e-9)
    assert si_sdr(5.0 * s, s + e) == pytest.approx(base, abs=1e-9)
    assert si_sdr(s + 2.0, s + e - 1.0) == pytest.approx(base, abs=1e-9)  # mean removed
    assert si_sdr(s, 2 * s) == math.inf


def test_si_sdr_bad_input():
    with pytest.raises(ValueError):
        si_sdr(np.ones(100), np.ones(101))
    with pytest.raises(ValueError):
        si_sdr(np.ones(100), np.arange(100.0))          # constant reference
    with pytest.raises(ValueError):
        si_sdr(np.zeros((10, 10)), np.zeros((10, 10)))
    with pytest.raises(ValueError):
        si_sdr([], [])


# ---------------------------------------------------------------------------
# PESQ / STOI sanity
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def clean3():
    return speech_like(FS, 3.0, seed=4)


def test_pesq_wb_sanity(clean3):
    high = pesq_wb(clean3, clean3, FS)
    low = pesq_wb(clean3, add_white_noise(clean3, 0.0), FS)
    assert high > 4.0
    assert 1.0 <= low < high - 1.0


def test_pesq_wb_resamples(clean3):
    x8 = speech_like(8000, 3.0, seed=4)
    assert pesq_wb(x8, x8, 8000) > 4.0


def test_pesq_wb_errors(clean3):
    with pytest.raises(ValueError, match="0.25 s"):
        pesq_wb(clean3[:3000], clean3[:3000], FS)
    with pytest.raises(ValueError):
        pesq_wb(clean3, clean3[:-1], FS)
    with pytest.raises(ValueError):
        pesq_wb(clean3, clean3, 0)


def test_stoi_sanity(clean3):
    high = stoi(clean3, clean3, FS)
    low = stoi(clean3, add_white_noise(clean3, -5.0), FS)
    assert high > 0.99
    assert low < high - 0.05


def test_stoi_errors(clean3):
    with pytest.raises(ValueError, match="non-silent"):
        stoi(clean3[:2000], clean3[:2000], FS)
    with pytest.raises(ValueError):
        stoi(clean3, clean3[:-1], FS)
    with pytest.raises(ValueError):
        stoi(clean3, clean3, -1)


def test_si_sdr_reference_equals_si_sdr():
    """The precomputed-reference form (two dot products per estimate) is the same
    quantity as the textbook form of si_sdr, for estimates with an offset too."""
    rng = np.random.default_rng(11)
    s = rng.standard_normal(4000) + 0.3
    ref = SiSdrReference(s)
    for k in range(5):
        est = 0.7 * s + (0.2 + 0.3 * k) * rng.standard_normal(s.size) - 0.5
        assert ref.score(est) == pytest.approx(si_sdr(s, est), abs=1e-9)
    with pytest.raises(ValueError, match="same length"):
        ref.score(s[:-1])


# ---------------------------------------------------------------------------
# float32 fast path and the shared input check
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 2])
@pytest.mark.parametrize("snr_db", [30.0, 0.0])
def test_fwsegsnr_float32_close_to_float64(seed, snr_db):
    # float32 STFT and band filtering, float64 frame SNRs. Measured on these signals
    # (seeds 0..2, SNR -5..30 dB): frames differ by <= 3.1e-3 dB, means by <= 1.6e-5 dB
    # (a frame's error is relative to that frame's own spectrum, so it does not grow
    # with the signal's length; docs/measurements.md has the study's figures).
    clean = speech_like(FS, 2.0, seed=seed)
    y = add_white_noise(clean, snr_db, seed=seed + 5)
    ref64 = FwSegSnrReference(clean, FS)
    ref32 = FwSegSnrReference(clean.astype(np.float32), FS, dtype=np.float32)
    assert ref32.dtype == np.float32
    f64, f32 = ref64.score_frames(y), ref32.score_frames(y.astype(np.float32))
    assert np.max(np.abs(f32 - f64)) < 5e-3
    assert abs(f32.mean() - f64.mean()) < 5e-5
    # not bit-identical: the float32 path really computes in float32
    assert np.any(f32 != f64)
    # float64 input to the float32 analysis: cast block by block, same values
    np.testing.assert_allclose(FwSegSnrReference(clean, FS, dtype=np.float32).score_frames(y),
                               f32, rtol=0, atol=1e-9)


def test_fwsegsnr_float32_band_sums_are_float64(clean):
    # Only the spectra are float32: the band sums are a float64 product of them, so the
    # BLAS kernel's rounding (1e-16 then, 1e-7 in a float32 sgemm) cannot decide a band
    # whose reference and processed energies agree to 1e-7. A float32 product misses
    # this by ~1e-7 relative.
    p = metrics.fwsegsnr_params(FS)
    window, bank = metrics._filter_bank(p, np.float32)
    assert window.dtype == np.float32 and bank.dtype == np.float64
    x = clean[:20 * p["skiprate"] + p["winlength"]]
    got = metrics._band_energies(x, 20, p, (window, bank))
    seg = np.add(x, np.float32(metrics._EPS), dtype=np.float32)
    frames = np.lib.stride_tricks.sliding_window_view(seg, p["winlength"])[::p["skiprate"]][:20]
    spec = np.abs(scipy.fft.rfft(frames * window, n=p["n_fft"], axis=1)[:, :p["n_fftby2"]])
    band = spec.astype(np.float64) @ bank
    np.testing.assert_allclose(got, band[:, :-1] / band[:, -1:], rtol=1e-13, atol=0)


def test_rounding_noise_in_silence_counts_as_silence(clean, monkeypatch):
    # A simulated reference is not exactly 0 before its first sound: an FFT
    # convolution leaves rounding noise of about eps times its peak there, as large
    # as the eps comp_fwseg.m adds, and the noise's pattern (which any rounding
    # change redraws) then sets those frames' SNR. Below ROUNDING_FLOOR of the peak a
    # sample is the 0 it stands for: every realisation scores as exact silence.
    quiet = int(0.2 * FS)
    ref = clean.copy()
    ref[:quiet] = 0.0
    rng = np.random.default_rng(11)
    residual = 1e-5 * rng.standard_normal(ref.size)      # the processed side hears a little
    y = ref + residual

    def noisy(seed):
        r = ref.copy()
        r[:quiet] = 2e-16 * np.abs(clean).max() * np.random.default_rng(seed).standard_normal(quiet)
        return r

    exact = fwsegsnr_frames(ref, y, FS)
    for seed in (1, 2):
        np.testing.assert_array_equal(fwsegsnr_frames(noisy(seed), y, FS), exact)
    # without the floor the noise decides: two realisations disagree
    monkeypatch.setattr(metrics, "ROUNDING_FLOOR", 0.0)
    a, b = fwsegsnr_frames(noisy(1), y, FS), fwsegsnr_frames(noisy(2), y, FS)
    assert abs(a.mean() - b.mean()) > 1e-3
    # a real signal far below the speech (1e-11 of its peak) is not touched
    r = ref.copy()
    r[:quiet] = 1e-11 * np.abs(clean).max() * rng.standard_normal(quiet)
    monkeypatch.setattr(metrics, "ROUNDING_FLOOR", 1e-13)
    np.testing.assert_allclose(fwsegsnr_frames(r, y, FS),
                               matlab_fwseg(r, y, FS, return_frames=True), atol=1e-9)


def test_fwsegsnr_checked_and_dtype_arguments(clean):
    y = add_white_noise(clean, 10.0)
    ref = FwSegSnrReference(clean, FS)
    assert ref.score(y, checked=True) == ref.score(y)
    with pytest.raises(ValueError, match="float64 or float32"):
        FwSegSnrReference(clean, FS, dtype=np.float16)
    # a float32 signal in the float64 (faithful) analysis is upcast: the loop
    # transcription on the same float32 values agrees as tightly as for float64 input
    x32, y32 = clean[:8000].astype(np.float32), y[:8000].astype(np.float32)
    np.testing.assert_allclose(fwsegsnr_frames(x32, y32, FS),
                               matlab_fwseg(x32, y32, FS, return_frames=True),
                               rtol=0, atol=1e-9)


def test_as_signal_finite_check_and_no_copy():
    from sim.metrics.signals import as_signal

    x = np.linspace(-1, 1, 1001)
    assert as_signal(x, "x") is x                            # float64: never copied
    x32 = x.astype(np.float32)
    assert as_signal(x32, "x", float32_ok=True) is x32
    assert as_signal(x32, "x").dtype == np.float64
    assert as_signal(np.arange(5), "x").dtype == np.float64
    # huge but finite samples overflow the sum: the exact test then decides
    big = np.full(10, 1e308)
    assert as_signal(big, "x") is big
    for bad in (np.nan, np.inf, -np.inf):
        z = x.copy()
        z[500] = bad
        with pytest.raises(ValueError, match="x contains NaN or Inf"):
            as_signal(z, "x")
        with pytest.raises(ValueError, match="NaN or Inf"):
            as_signal(z.astype(np.float32), "x", float32_ok=True)
    z = x.copy()
    z[[3, 7]] = [np.inf, -np.inf]                            # the sum is NaN
    with pytest.raises(ValueError, match="NaN or Inf"):
        as_signal(z, "x")


def test_si_sdr_reference_float32_accumulates_in_float64():
    """float32 signals: the sums run in float64 over blocks, so the only error is
    the inputs' own rounding; measured 1e-9..1e-7 dB against float64 signals."""
    rng = np.random.default_rng(12)
    n = 3 * (1 << 16) + 123                                   # several blocks
    s = rng.standard_normal(n)
    est = 0.8 * s + 0.05 * rng.standard_normal(n) + 0.01      # about 24 dB
    s32, e32 = s.astype(np.float32), est.astype(np.float32)
    got = SiSdrReference(s32).score(e32)
    # the textbook form on the same float32 values (upcast): accumulation order only
    assert got == pytest.approx(si_sdr(s32.astype(float), e32.astype(float)), abs=1e-9)
    assert got == pytest.approx(si_sdr(s, est), abs=1e-6)
    assert SiSdrReference(s32).score(e32, checked=True) == got
    with pytest.raises(ValueError, match="NaN or Inf"):
        SiSdrReference(s32).score(np.full(n, np.nan, np.float32))


def test_si_sdr_reference_refuses_constant_reference():
    for c in (0.0, 0.1, 3.0):
        with pytest.raises(ValueError, match="constant"):
            SiSdrReference(np.full(5000, c))
