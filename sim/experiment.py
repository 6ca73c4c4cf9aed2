"""The two-speaker study (Barfuss, Buerger, Podschus & Kellermann, HSCMA 2017).

For each interferer polar angle ``theta_int`` (90 and 73.3 deg), each target azimuth and
each interferer azimuth (the grid of the scenario's ``study`` section), with the target
direction known:

* input fwSegSNR: reference = the target component at the frontmost microphone (the one
  nearest the facing direction +y of the head frame), processed = the mixture there;
* output fwSegSNR of the 1-D and the 2-D RLSFI beamformer steered at the target:
  reference = the target component at the beamformer output, processed = the output;
* SI-SDR with the same reference/processed pairs (and PESQ / STOI if asked for);
* averaged over the interferer positions per target azimuth (:mod:`sim.report`).

Linearity
---------
Everything between a dry source signal and a scored signal is linear and
time-invariant, so the experiment never forms 12-channel mixtures:

1. RIRs are computed once per *distinct* source position (7 target + 12 interferer
   positions for the default grid), cached on disk (:mod:`sim.cache`); with
   ``study.source_directivity`` every source has that pattern and faces the head
   centre, so the position still determines the RIR (the pattern is in the cache key).
2. One beamformer design per (look direction, dimension): 7 looks x {1-D, 2-D} = 14.
3. For a source with RIR ``r`` (N, T) and a beamformer with FIR filters ``h`` (N, L),
   the *effective response* ``e = sum_n r_n * h_n`` (length T + L - 1) is a single
   channel; the source's contribution to the beamformer output is ``s * e``: one
   convolution (:func:`scipy.signal.oaconvolve`) of the dry signal per (source,
   design) instead of N convolutions plus N filterings per scene. The input signals
   at the frontmost microphone are ``s * r_m0`` likewise.
4. The target component of a (target, design) pair is the same for every interferer
   position, so the fwSegSNR reference analysis (:class:`sim.metrics.FwSegSnrReference`)
   and the SI-SDR reference statistics are computed once per pair and every mixture
   is scored against them.

:func:`naive_output` implements the direct 12-channel way (for the equivalence test
and the benchmark).

Building blocks for other engines (e.g. the Monte-Carlo batch): :func:`frontmost_mic`,
:func:`effective_response`, :func:`render`, :func:`design_beamformers`,
:func:`source_rirs`, :class:`TargetScorer` and :func:`evaluate_scene` (one scene with
any number of interferers at arbitrary positions).

All signals are truncated to the length of the dry signals (the first ``len(dry)``
samples of every convolution), so reference and processed signals are aligned sample
by sample (the beamformer's modelling delay, ``L/2``, is common to both).
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.fft import next_fast_len
from scipy.signal import oaconvolve

from beamforming.beamformer import design_beamformer, design_grid
from beamforming.fir import fir_freqs
from beamforming.measures import diffuse_matrix, directivity_index, white_noise_gain
from sim.cache import Cache, code_fingerprint, key_of
from sim.geometry import Directions, sphere_grid
from sim.head.base import frontmost_mic
from sim.metrics import FwSegSnrReference, SiSdrReference, pesq_wb, stoi
from sim.mix import apply_mic_gains, mismatch_gains
from sim.report import summary_table, write_report
from sim.room import SourceDirectivity
from sim.scenario import derive_seed, load_scenario
from sim.scene import build_head, build_room, speech_seed
from sim.speech import speech_signal

__all__ = [
    "DIMS",
    "DesignResult",
    "StudyResult",
    "TargetScorer",
    "TransferMemo",
    "apply_mismatch",
    "blas_threads",
    "channel_name",
    "column",
    "design_beamformer_cached",
    "design_beamformers",
    "direction_key",
    "dry_signals",
    "effective_response",
    "evaluate_scene",
    "frontmost_mic",
    "naive_output",
    "position_key",
    "render",
    "room_description",
    "run_study",
    "source_rirs",
    "study_plan",
]

#: Beamformer dimensions of the study and their column prefixes.
DIMS = ("1d", "2d")
#: Metrics computed unless the scenario asks otherwise.
DEFAULT_METRICS = ("fwsegsnr", "si_sdr")
#: Bump when design_beamformer_cached changes what it computes (invalidates cached designs).
DESIGN_VERSION = 3
KNOWN_METRICS = ("fwsegsnr", "si_sdr", "pesq", "stoi")
_METRIC_SUFFIX = {"fwsegsnr": "db", "si_sdr": "si_sdr_db", "pesq": "pesq", "stoi": "stoi"}


def column(channel: str, metric: str) -> str:
    """Column name of a channel's metric: ``input_db``, ``rlsfi_2d_si_sdr_db``, ..."""
    return f"{channel}_{_METRIC_SUFFIX[metric]}"


def channel_name(dim: str) -> str:
    """``"1d"`` -> ``"rlsfi_1d"``."""
    return f"rlsfi_{dim}"


# =====================================================================================
# signal building blocks
# =====================================================================================
def effective_response(rir: np.ndarray, fir: np.ndarray) -> np.ndarray:
    """Single-channel response ``sum_n rir_n * fir_n`` of a source through a beamformer.

    Parameters
    ----------
    rir : ndarray, shape (N, T)
        Room impulse responses from one source position to the N microphones.
    fir : ndarray, shape (N, L)
        Beamformer FIR filters.

    Returns
    -------
    ndarray, shape (T + L - 1,)
        Exact (FFT of the full linear-convolution length, no wrap-around).
    """
    r = np.atleast_2d(np.asarray(rir, dtype=float))
    h = np.atleast_2d(np.asarray(fir, dtype=float))
    if r.shape[0] != h.shape[0]:
        raise ValueError(f"RIR has {r.shape[0]} channels but the beamformer {h.shape[0]}")
    n = r.shape[1] + h.shape[1] - 1
    nfft = next_fast_len(int(n), real=True)
    spec = np.einsum("nk,nk->k", np.fft.rfft(r, nfft, axis=1), np.fft.rfft(h, nfft, axis=1))
    return np.fft.irfft(spec, nfft)[:n]


def render(dry: np.ndarray, response: np.ndarray, n_samples: int | None = None) -> np.ndarray:
    """``dry * response`` (linear convolution) truncated to ``n_samples`` (default len(dry))."""
    n = len(dry) if n_samples is None else int(n_samples)
    return oaconvolve(np.asarray(dry, float), np.asarray(response, float))[:n]


def naive_output(dry: Mapping[str, np.ndarray], rirs: Mapping[str, np.ndarray],
                 fir: np.ndarray | None, n_samples: int | None = None) -> dict[str, np.ndarray]:
    """The direct way: N-channel source images, then the filter-and-sum beamformer.

    For each source, convolve its dry signal with each of the N RIR channels (the
    microphone signals), then filter each channel with its FIR filter and sum
    (``fir=None``: return the N-channel images). Used to check the linear shortcut.
    """
    out = {}
    for name, s in dry.items():
        r = np.asarray(rirs[name], float)
        n = len(s) if n_samples is None else int(n_samples)
        mics = np.stack([oaconvolve(s, r[k])[:n] for k in range(r.shape[0])])
        if fir is None:
            out[name] = mics
        else:
            out[name] = sum(oaconvolve(mics[k], fir[k])[:n] for k in range(mics.shape[0]))
    return out


class TargetScorer:
    """All metrics of many processed signals against one target reference.

    The fwSegSNR reference analysis and the SI-SDR reference statistics are computed
    once (:class:`sim.metrics.FwSegSnrReference`, :class:`sim.metrics.SiSdrReference`);
    :meth:`score` then costs one STFT (fwSegSNR) and two dot products (SI-SDR) per
    processed signal.
    """

    def __init__(self, reference: np.ndarray, fs: float, metrics: Sequence[str] = DEFAULT_METRICS):

        self.reference = np.asarray(reference, dtype=float)
        self.fs = float(fs)
        self.metrics = tuple(metrics)
        unknown = set(self.metrics) - set(KNOWN_METRICS)
        if unknown:
            raise ValueError(f"unknown metrics {sorted(unknown)}; known: {KNOWN_METRICS}")
        if "fwsegsnr" in self.metrics:
            self._fw = FwSegSnrReference(self.reference, self.fs)
        if "si_sdr" in self.metrics:
            self._si = SiSdrReference(self.reference)

    def si_sdr(self, estimate: np.ndarray) -> float:
        """SI-SDR of ``estimate`` against the target reference, dB."""
        return self._si.score(estimate)

    def score(self, processed: np.ndarray) -> dict[str, float]:
        """``{metric: value}`` for one processed signal (same length as the reference)."""

        out = {}
        for m in self.metrics:
            if m == "fwsegsnr":
                out[m] = self._fw.score(processed)
            elif m == "si_sdr":
                out[m] = self.si_sdr(processed)
            elif m == "pesq":
                out[m] = pesq_wb(self.reference, processed, self.fs)
            elif m == "stoi":
                out[m] = stoi(self.reference, processed, self.fs)
        return out


# =====================================================================================
# beamformer designs
# =====================================================================================
@dataclass(frozen=True, eq=False)
class DesignResult:
    """One RLSFI design as the experiment uses it (what the cache stores).

    Attributes
    ----------
    dim : str
        ``"1d"`` (ring grid in the horizontal plane) or ``"2d"`` (sphere grid).
    look : Directions
        Look direction (length 1), head frame.
    freqs_hz : ndarray (F,)
        Design frequencies ``np.fft.rfftfreq(L, 1/fs)``.
    weights : ndarray complex (F, N)
    fir : ndarray (N, L)
    wng_db : ndarray (F,)
        White-noise gain of the weights.
    di_db : ndarray (F,)
        Directivity index of the weights (sphere-grid quadrature; for a measured head
        only over the covered directions, weights renormalised to 4 pi).
    n_grid : int
        Number of design directions.
    """

    dim: str
    look: Directions
    freqs_hz: np.ndarray
    weights: np.ndarray
    fir: np.ndarray
    wng_db: np.ndarray
    di_db: np.ndarray
    n_grid: int

    @property
    def name(self) -> str:
        return channel_name(self.dim)

    @property
    def look_deg(self) -> tuple[float, float]:
        return float(self.look.azimuth_deg[0]), float(self.look.theta_deg[0])


def _di_grid(head, step_deg: float = 5.0) -> Directions:
    """The DI's sphere grid, limited to a measured head's coverage with its quadrature
    weights rescaled to 4 pi (the DI then averages over the covered directions)."""

    grid = design_grid("2d", head, step_deg)
    if grid.n < sphere_grid(step_deg).n:
        grid = Directions(grid.phi, grid.theta, grid.weights * (4 * np.pi / grid.weights.sum()))
    return grid


_CODE_FP: dict[str, str] = {}


def _code(*mods: str) -> str:
    key = ",".join(mods)
    if key not in _CODE_FP:
        _CODE_FP[key] = code_fingerprint(*mods)
    return _CODE_FP[key]


class TransferMemo:
    """Per-run memo of the (cached) head transfer matrices of the design grids (and
    their diffuse-field matrices); share one between design_beamformer_cached calls."""

    def __init__(self, head, cache: Cache):
        self.head, self.cache, self.memo, self.cmemo = head, cache, {}, {}

    def __call__(self, freqs: np.ndarray, grid: Directions) -> np.ndarray:

        k = key_of("G", {"f": freqs, "grid": grid})
        if k not in self.memo:
            params = {"head": self.head, "freqs_hz": freqs, "grid": grid,
                      "code": _code("sim.head.sphere", "sim.head.sofa", "sim.head.freefield")}

            def compute():
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    return {"G": np.asarray(self.head.transfer(freqs, grid))}

            if len(self.memo) >= 2:                     # keep the two latest grids
                self.memo.pop(next(iter(self.memo)))
            self.memo[k] = self.cache.get_or_compute("G", params, compute)["G"]
        return self.memo[k]

    def diffuse(self, freqs: np.ndarray, grid: Directions) -> np.ndarray:
        """:func:`diffuse_matrix` of a grid (memoised; G from the cache)."""

        k = key_of("C", {"f": freqs, "grid": grid})
        if k not in self.cmemo:
            self.cmemo[k] = diffuse_matrix(self(freqs, grid), grid)
        return self.cmemo[k]


def design_beamformer_cached(head, look: Directions, dim: str, *, fs: float, length: int = 1024,
                             wng_db: float = -20.0, beamwidth_deg: float = 20.0,
                             grid_step_deg: float = 5.0, cache: Cache | None = None,
                             transfer=None) -> DesignResult:
    """One RLSFI design (weights, FIR filters, WNG, DI), from the cache if possible.

    The design solves :func:`beamforming.design_rlsfi` at ``fir_freqs(length, fs)`` on
    :func:`design_grid` with the desired response :func:`beamforming.desired_response`
    (``beamwidth_deg``), then realises it with :func:`beamforming.fir_filters`.
    The cache key holds the head fingerprint, every parameter and the source of the
    beamforming modules, so a change of any of them recomputes the design.
    """

    cache = cache if cache is not None else Cache()
    transfer = transfer if transfer is not None else TransferMemo(head, cache)
    freqs = fir_freqs(length, fs)
    params = {"head": head, "look": look, "dim": dim, "fs": fs, "length": length,
              "wng_db": wng_db, "beamwidth_deg": beamwidth_deg, "grid_step_deg": grid_step_deg,
              "code": _code("beamforming.beamformer", "beamforming.rlsfi",
                            "beamforming.desired", "beamforming.fir", "beamforming.measures"),
              "design_version": DESIGN_VERSION}

    def compute():
        grid = design_grid(dim, head, grid_step_deg)
        # A measured head's transfer vanishes towards DC, where even delay-and-sum
        # misses the WNG bound: there the design takes the maximum-WNG weights.
        des, fir = design_beamformer(head, look, dim, wng_db, beamwidth_deg, fs, length,
                                     G=transfer(freqs, grid), grid=grid, infeasible="max_wng")
        weights = des.weights
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dl = np.asarray(head.transfer(freqs, look))[:, 0, :]
        dig = _di_grid(head, grid_step_deg)
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            di = directivity_index(weights, head, freqs, look, d=dl,
                                   diffuse=transfer.diffuse(freqs, dig))
            wng = white_noise_gain(weights, head, freqs, look)
        ok = np.ones(freqs.size, bool) if des.wng_feasible is None else des.wng_feasible
        return {"weights": weights, "fir": fir, "wng_db": wng, "di_db": di,
                "n_grid": np.asarray(grid.n), "rlsfi_mask": ok}

    a = cache.get_or_compute("design", params, compute)
    return DesignResult(dim=dim, look=look, freqs_hz=freqs, weights=a["weights"], fir=a["fir"],
                        wng_db=a["wng_db"], di_db=a["di_db"], n_grid=int(a["n_grid"]))


def design_beamformers(head, looks: Iterable[Directions], dims: Sequence[str] = DIMS, *,
                       fs: float, cache: Cache | None = None, **kwargs) -> dict:
    """Designs for every (look, dim): ``{(look_key, dim): DesignResult}``.

    ``look_key`` is :func:`direction_key` of the look. The head transfer matrix of each
    design grid is computed (or loaded) once and shared by all looks.
    """
    cache = cache if cache is not None else Cache()
    memo = TransferMemo(head, cache)
    out = {}
    for dim in dims:                       # dim outer: one grid's G in memory at a time
        for look in looks:
            k = (direction_key(look), dim)
            if k not in out:
                out[k] = design_beamformer_cached(head, look, dim, fs=fs, cache=cache,
                                                  transfer=memo, **kwargs)
    return out


def direction_key(d: Directions) -> tuple[float, float]:
    """Hashable (azimuth_deg, theta_deg) of a single direction, rounded to 1e-6 deg."""
    return (round(float(d.azimuth_deg[0]) % 360.0, 6), round(float(d.theta_deg[0]), 6))


# =====================================================================================
# RIRs
# =====================================================================================
def position_key(p) -> tuple[float, float, float]:
    """Hashable room position rounded to 1e-9 m."""
    return tuple(round(float(v), 9) for v in np.asarray(p, float).ravel()[:3])


def source_rirs(room, positions: Iterable, *, cache: Cache | None = None,
                room_params: Any = None, workers: int = 1,
                directivity: str = "omni") -> dict:
    """RIRs ``{position_key: (N, T)}`` of the distinct positions, cached on disk.

    ``room_params`` must describe the room completely (the scenario's room section,
    the head, fs, seed ...); without it nothing is cached (a room object cannot be
    fingerprinted reliably). ``directivity``: the sources' pattern
    (:data:`sim.room.DIRECTIVITY_PATTERNS`), every source facing the head centre; it
    enters the cache key unless it is ``"omni"`` (whose key is the one without
    directivity).
    """
    cache = cache if cache is not None else Cache()
    keys = list(dict.fromkeys(position_key(p) for p in positions))
    out: dict = {}
    todo = []
    for k in keys:
        params = None
        if room_params is not None and cache.enabled:
            params = {"room": room_params, "position": list(k),
                      "code": _code("sim.room", "sim.scene")}
            if directivity != "omni":
                params["directivity"] = {"pattern": directivity, "facing": "head"}
            hit = cache.load("rir", params)
            if hit is not None:
                cache.stats._count("rir", "hits")
                out[k] = hit["rir"]
                continue
        todo.append((k, params))
    if todo:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            rirs = _compute_rirs(room, [k for k, _ in todo], workers, directivity)
        if caught:                  # e.g. SofaHead coverage warnings: one summary line
            first = str(caught[0].message)
            warnings.warn(f"{len(caught)} warnings while computing {len(todo)} RIRs, the "
                          f"first: {first}", UserWarning, stacklevel=2)
        for (k, params), r in zip(todo, rirs):
            cache.stats._count("rir", "misses")
            if params is not None:
                cache.store("rir", params, {"rir": r})
            out[k] = r
    return out


def room_description(scenario, head) -> dict:
    """Everything a scenario's RIRs depend on, for the cache key: the room and head
    sections, the head's content fingerprint, fs, seed and the mesh file's bytes."""
    import hashlib

    desc = {"room": scenario.room, "head_cfg": scenario.head, "head": head,
            "fs": int(scenario.fs), "seed": int(scenario.seed)}
    mesh = getattr(scenario.room, "mesh", None)
    if mesh:
        try:
            desc["mesh_sha256"] = hashlib.sha256(Path(mesh).read_bytes()).hexdigest()
        except OSError:
            desc["mesh_sha256"] = None
    return desc


def _compute_rirs(room, keys, workers, directivity="omni"):
    # Serial: 19 RIRs of the default scenario take ~2-3 s, less than starting a pool
    # that would also have to pickle the room.
    if directivity == "omni":
        return [np.asarray(room.rir(np.asarray(k)), float) for k in keys]
    return [np.asarray(room.rir(np.asarray(k), directivity=SourceDirectivity.towards(
        directivity, k, room.head_position)), float) for k in keys]


# =====================================================================================
# one scene, general (for other engines)
# =====================================================================================
def evaluate_scene(head, room, designs: Mapping[str, Any], sources: Mapping[str, Any],
                   dry: Mapping[str, np.ndarray], fs: float,
                   metrics: Sequence[str] = DEFAULT_METRICS, *, target: str = "target",
                   rirs: Mapping[str, np.ndarray] | None = None, ref_mic: int | None = None,
                   n_samples: int | None = None) -> dict[str, float]:
    """Metrics of one scene with any number of interferers at arbitrary positions.

    Parameters
    ----------
    head : HeadModel
    room : HeadRoom or None
        Used for ``room.rir(position)`` of sources without an entry in ``rirs``.
    designs : mapping
        ``{channel_name: DesignResult | (N, L) FIR array}``, e.g. ``{"rlsfi_2d": d}``.
    sources : mapping
        ``{source_name: room position (3,)}``; ``target`` names the target source,
        every other source is an interferer.
    dry : mapping
        ``{source_name: 1-D dry signal}`` (levels as they are to be mixed).
    fs : float
    metrics : sequence of {"fwsegsnr", "si_sdr", "pesq", "stoi"}
    rirs : mapping, optional
        Precomputed ``{source_name: (N, T)}``.
    ref_mic : int, optional
        Input microphone (default :func:`frontmost_mic`).
    n_samples : int, optional
        Signal length (default: the shortest dry signal).

    Returns
    -------
    dict
        ``{"input_db": ..., "input_si_sdr_db": ..., "<channel>_db": ..., ...}``.
    """
    if target not in sources:
        raise ValueError(f"target source {target!r} is not among the sources {list(sources)}")
    rirs = dict(rirs or {})
    for name, pos in sources.items():
        if name not in rirs:
            rirs[name] = np.asarray(room.rir(np.asarray(pos, float)), float)
    n = int(n_samples) if n_samples is not None else min(len(dry[s]) for s in sources)
    m0 = frontmost_mic(head) if ref_mic is None else int(ref_mic)
    channels = {"input": {s: rirs[s][m0] for s in sources}}
    for cname, d in designs.items():
        fir = d.fir if hasattr(d, "fir") else np.asarray(d)
        channels[cname] = {s: effective_response(rirs[s], fir) for s in sources}
    out: dict[str, float] = {}
    for cname, resp in channels.items():
        y_t = render(dry[target], resp[target], n)
        y = y_t.copy()
        for s in sources:
            if s != target:
                y += render(dry[s], resp[s], n)
        for m, v in TargetScorer(y_t, fs, metrics).score(y).items():
            out[column(cname, m)] = v
    return out


# =====================================================================================
# the study
# =====================================================================================
@dataclass
class StudyScene:
    """One scene of the study grid, in the form the engine needs."""

    index: int
    theta_int_deg: float
    target_azimuth_deg: float
    interferer_azimuth_deg: float
    target: str                          # source name of the target
    target_position: tuple               # position key
    interferers: tuple                   # ((source name, position key), ...)
    look: Directions                     # target direction, head frame

    @property
    def interferer_positions(self) -> tuple:
        return tuple(p for _, p in self.interferers)


@dataclass
class StudyPlan:
    """Everything :func:`run_study` reads from a scenario (see :func:`study_plan`)."""

    name: str
    fs: int
    seed: int
    scenes: list
    speech: dict                 # source name -> speech spec
    speech_seeds: dict           # source name -> seed (sim.scene.speech_seed)
    levels_db: dict              # source name -> level at the source, dB re unit power
    duration_s: float
    dims: tuple
    wng_db: float
    beamwidth_deg: float
    fir_length: int
    grid_step_deg: float
    metrics: tuple
    mismatch: Any = None
    self_noise_snr_db: float | None = None
    source_directivity: str = "omni"     # pattern of every source, facing the head


@dataclass
class StudyResult:
    """Result of :func:`run_study`.

    Attributes
    ----------
    scenes : DataFrame
        One row per scene: ``theta_int_deg, target_azimuth_deg, interferer_azimuth_deg,
        input_db, rlsfi_1d_db, rlsfi_2d_db, input_si_sdr_db, rlsfi_1d_si_sdr_db,
        rlsfi_2d_si_sdr_db`` (+ ``*_pesq``, ``*_stoi`` if asked for).
    designs : dict
        ``{(look_key, dim): DesignResult}``.
    design_curves : DataFrame
        WNG and DI per frequency of every design: ``freq_hz, dim, look_azimuth_deg,
        look_theta_deg, wng_db, di_db``.
    plan : StudyPlan
    timings : dict
        Seconds per stage.
    info : dict
        Reference microphone, signal length, cache statistics, ...
    """

    scenes: pd.DataFrame
    designs: dict
    design_curves: pd.DataFrame
    plan: StudyPlan
    timings: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    files: list = field(default_factory=list)

    def summary(self) -> pd.DataFrame:
        """Per (theta_int, target azimuth) table (see :func:`sim.report.summary_table`)."""

        return summary_table(self.scenes, self.plan.dims, self.plan.metrics)


def study_plan(scenario, quick: bool = False) -> StudyPlan:
    """Read the study from a :class:`sim.scenario.Scenario` (it needs a ``study`` section).

    Levels, seeds and speech follow :func:`sim.scene.simulate_scene` / :func:`sim.mix.mix`
    exactly: unit mean power per dry signal times ``10 ** (level_db / 20)``, speech
    seed ``speech_seed(scenario, source name)``.
    """

    if getattr(scenario, "study", None) is None:
        raise ValueError(f"scenario {scenario.name!r} has no 'study' section; run_study "
                         "needs the study grid (use sim.render for single scenes)")
    speech, seeds, levels = {}, {}, {}
    scenes = []
    for sc in scenario.scenes():
        targets, interferers = sc.targets, sc.interferers
        if len(targets) != 1:
            raise ValueError(f"scene {sc.label!r}: the study needs exactly one target")
        for src in sc.sources:
            for table, value in ((speech, src.speech), (levels, float(src.level_db))):
                if table.setdefault(src.name, value) != value:
                    raise ValueError(f"source {src.name!r} changes its speech/level between "
                                     "scenes; the study engine needs one dry signal per name")
            seeds[src.name] = speech_seed(scenario, src.name)
        t = targets[0]
        scenes.append(StudyScene(
            index=sc.index, theta_int_deg=float(sc.interferer_theta_deg),
            target_azimuth_deg=float(sc.target_azimuth_deg),
            interferer_azimuth_deg=float(sc.interferer_azimuth_deg),
            target=t.name, target_position=position_key(t.position_m),
            interferers=tuple((i.name, position_key(i.position_m)) for i in interferers),
            look=t.direction))
    bf = scenario.beamformer
    metrics = tuple(scenario.metrics)
    for req in reversed(DEFAULT_METRICS):        # the study always reports these two
        if req not in metrics:
            metrics = (req,) + metrics
    return StudyPlan(
        name=scenario.name, fs=int(scenario.fs), seed=int(scenario.seed), scenes=scenes,
        speech=speech, speech_seeds=seeds, levels_db=levels,
        duration_s=float(scenario.speech.quick_duration_s if quick
                         else scenario.speech.duration_s),
        dims=tuple(bf.designs), wng_db=float(bf.wng_db), beamwidth_deg=float(bf.beamwidth_deg),
        fir_length=int(bf.fir_length), grid_step_deg=float(bf.grid_step_deg), metrics=metrics,
        mismatch=scenario.head.mismatch, self_noise_snr_db=scenario.head.self_noise_snr_db,
        source_directivity=str(scenario.study.source_directivity))


def dry_signals(plan: StudyPlan) -> dict[str, np.ndarray]:
    """The dry signal of every source name, levelled as :func:`sim.mix.mix` does
    (unit mean power, then ``10 ** (level_db / 20)``), cut to a common length."""

    out = {}
    for name, spec in plan.speech.items():
        x = speech_signal(spec, plan.fs, plan.duration_s, seed=plan.speech_seeds[name])
        out[name] = x * (10.0 ** (plan.levels_db[name] / 20.0) / np.sqrt(np.mean(x ** 2)))
    n = min(len(x) for x in out.values())
    return {k: v[:n] for k, v in out.items()}


def apply_mismatch(rirs: Mapping, n_mics: int, mismatch, seed: int) -> dict:
    """Fold the microphone mismatch of :func:`sim.mix.mix` into the RIRs.

    The gain part is exact (a per-channel factor); a phase part is applied to the RIR
    with the same analytic-signal rotation ``mix`` applies to the images (exact up to
    the finite length of the Hilbert transform of the RIR).
    """

    gains = mismatch_gains(n_mics, mismatch, derive_seed(seed, "mix"))
    if gains is None:
        return dict(rirs)

    return {k: apply_mic_gains(np.asarray(r, float), gains) for k, r in rirs.items()}


# -- the parallel engine ------------------------------------------------------------
#: Work shared with forked worker processes (set before the pool is created).
_WORK: dict = {}


def _openblas_libs():
    import ctypes

    try:
        with open("/proc/self/maps") as fh:
            paths = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower()
                            and ln.split()[-1].startswith("/")})
    except OSError:
        return []
    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for pre, suf in (("scipy_openblas", "64_"), ("scipy_openblas", ""),
                         ("openblas", "64_"), ("openblas", "")):
            set_ = getattr(lib, f"{pre}_set_num_threads{suf}", None)
            get_ = getattr(lib, f"{pre}_get_num_threads{suf}", None)
            if set_ is not None and get_ is not None:
                out.append((set_, get_))
                break
    return out


class blas_threads:
    """Context manager: every loaded OpenBLAS limited to ``n`` threads, restored after."""

    def __init__(self, n: int = 1):
        self.n = int(n)

    def __enter__(self):
        import ctypes

        self._libs = _openblas_libs()
        self._old = [int(get_()) for _, get_ in self._libs]
        for set_, _ in self._libs:
            set_(ctypes.c_int(self.n))
        return self

    def __exit__(self, *exc):
        import ctypes

        for (set_, _), old in zip(self._libs, self._old):
            set_(ctypes.c_int(old))
        return False


def limit_blas_threads(n: int = 1) -> int:
    """Limit every OpenBLAS loaded in this process to ``n`` threads (best effort).

    Finds the OpenBLAS libraries in ``/proc/self/maps`` (numpy's and scipy's wheels
    ship their own, with prefixed symbols) and calls their ``*set_num_threads*``
    function, as threadpoolctl does (not installed here). Returns how many libraries
    were limited (0 where this is not possible, e.g. not Linux).
    """
    import ctypes

    try:
        with open("/proc/self/maps") as fh:
            libs = sorted({ln.split()[-1] for ln in fh if "openblas" in ln.lower()
                           and ln.split()[-1].startswith("/")})
    except OSError:
        return 0
    done = 0
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                     "openblas_set_num_threads64_", "openblas_set_num_threads"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(ctypes.c_int(int(n)))
                done += 1
                break
    return done


class _pool:
    """A process pool of forked workers, each limited to one BLAS thread.

    Measured on the 2-core machine (quick study, evaluation only): forked workers
    that keep OpenBLAS's default two threads each ran *slower* with two processes
    (12.0 s) than one process (5.9 s) -- four spinning BLAS threads on two cores;
    with one BLAS thread per worker two workers beat one. Fork (not spawn) shares the
    dry signals and RIRs in ``_WORK`` copy-on-write and needs no ``__main__`` guard in
    the caller's script.
    """

    def __init__(self, workers: int, shared: dict | None = None):
        self.workers = workers

    def __enter__(self) -> ProcessPoolExecutor:
        import multiprocessing as mp

        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
        self._ex = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                       initializer=limit_blas_threads, initargs=(1,))
        return self._ex

    def __exit__(self, *exc):
        self._ex.shutdown(wait=True, cancel_futures=True)
        return False


def _channel_response(channel, pos_key):
    """Response of a source position through a channel: a mic or a design's FIR."""
    rir = _WORK["rirs"][pos_key]
    kind, arg = channel
    if kind == "mic":
        return rir[arg]
    return effective_response(rir, _WORK["firs"][arg])


def _unit(task):
    """Score all scenes of one target position through one channel.

    task = (column_prefix, channel, target name, target position key,
    [(scene_index, ((interferer name, position key), ...))]).
    Returns [(scene_index, {column: value})].
    """
    prefix, channel, tname, tkey, scenes = task
    W = _WORK
    n = W["n"]
    y_t = render(W["dry"][tname], _channel_response(channel, tkey), n)
    scorer = TargetScorer(y_t, W["fs"], W["metrics"])
    out = []
    for idx, interferers in scenes:
        y = y_t.copy()
        for iname, ikey in interferers:
            y += render(W["dry"][iname], _channel_response(channel, ikey), n)
        out.append((idx, {column(prefix, m): v for m, v in scorer.score(y).items()}))
    return out


def run_study(scenario, quick: bool = False, out_dir=None, progress: bool = True,
              cache: Cache | str | os.PathLike | None = None, *, workers: int | None = None,
              scene_filter=None, duration_s: float | None = None) -> StudyResult:
    """Run the two-speaker study of a scenario; write the report if ``out_dir`` is given.

    Parameters
    ----------
    scenario : Scenario or path
        A loaded :class:`sim.scenario.Scenario` (or a YAML path).
    quick : bool
        Speech of ``scenario.speech.quick_duration_s`` instead of ``duration_s``.
    out_dir : path, optional
        Write the report files there (:func:`sim.report.write_report`).
    progress : bool
        tqdm progress bar.
    cache : Cache, path or None
        Cache for designs, transfer matrices and RIRs (``None``: :class:`Cache()`, i.e.
        ``$HEADROOM_CACHE`` or ``./.cache/headroom``).
    workers : int, optional
        Worker processes for the RIRs and the metric evaluation (default
        ``min(2, os.cpu_count())``); 1 runs everything in this process.
    scene_filter : callable, optional
        ``scene_filter(StudyScene) -> bool`` to run a subset of the grid.
    duration_s : float, optional
        Override the speech duration (seconds).
    """
    t_start = time.perf_counter()
    timings: dict = {}
    if isinstance(scenario, (str, os.PathLike)):

        scenario = load_scenario(scenario)
    if not isinstance(cache, Cache):
        cache = Cache(cache)
    workers = int(workers) if workers is not None else max(1, min(2, os.cpu_count() or 1))
    plan = study_plan(scenario, quick=quick)
    if plan.self_noise_snr_db is not None:
        raise NotImplementedError(
            "head.self_noise_snr_db: sensor self-noise is not supported by the study engine "
            "(it exploits linearity in the sources); set it to null")
    if duration_s is not None:
        plan.duration_s = float(duration_s)
    if scene_filter is not None:
        plan.scenes = [s for s in plan.scenes if scene_filter(s)]
    if not plan.scenes:
        raise ValueError("the scenario defines no scene (or the filter removed them all)")

    # -- head, designs ------------------------------------------------------------------
    t0 = time.perf_counter()

    head = build_head(scenario)
    looks = list({direction_key(s.look): s.look for s in plan.scenes}.values())
    designs = design_beamformers(
        head, looks, plan.dims, fs=plan.fs, cache=cache, length=plan.fir_length,
        wng_db=plan.wng_db, beamwidth_deg=plan.beamwidth_deg, grid_step_deg=plan.grid_step_deg)
    timings["designs_s"] = time.perf_counter() - t0

    # -- RIRs ---------------------------------------------------------------------------
    t0 = time.perf_counter()
    room = build_room(scenario, head)
    positions = [s.target_position for s in plan.scenes] + [
        p for s in plan.scenes for p in s.interferer_positions]
    room_params = room_description(scenario, head)
    rirs = source_rirs(room, positions, cache=cache, room_params=room_params, workers=workers,
                       directivity=plan.source_directivity)
    rirs = apply_mismatch(rirs, head.n_mics, plan.mismatch, plan.seed)
    timings["rirs_s"] = time.perf_counter() - t0

    # -- dry speech -----------------------------------------------------------------------
    t0 = time.perf_counter()
    dry = dry_signals(plan)
    n = len(next(iter(dry.values())))
    timings["speech_s"] = time.perf_counter() - t0

    # -- evaluation -------------------------------------------------------------------------
    t0 = time.perf_counter()
    m0 = frontmost_mic(head)
    groups: dict = {}
    for s in plan.scenes:
        groups.setdefault((s.target, s.target_position), []).append(s)
    firs = {k: d.fir for k, d in designs.items()}
    tasks = []
    for (tname, tkey), group in groups.items():
        sc = [(s.index, s.interferers) for s in group]
        lk = direction_key(group[0].look)
        tasks.append(("input", ("mic", m0), tname, tkey, sc))
        for dim in plan.dims:
            tasks.append((channel_name(dim), ("fir", (lk, dim)), tname, tkey, sc))
    tasks.sort(key=lambda t: -len(t[4]))            # heaviest first: balanced pool
    shared = dict(rirs=rirs, firs=firs, dry=dry, n=n, fs=plan.fs, metrics=plan.metrics)
    _WORK.clear()
    _WORK.update(shared)
    rows: dict[int, dict] = {s.index: {} for s in plan.scenes}
    total = sum(len(t[4]) for t in tasks)
    bar = _progress(total, progress, f"{plan.name}: scenes x channels")
    try:
        if workers > 1 and len(tasks) > 1:
            with _pool(workers, shared) as ex:
                for res in ex.map(_unit, tasks):
                    _collect(rows, res, bar)
        else:
            with blas_threads(1):      # measured: multi-threaded BLAS only spins here
                for t in tasks:
                    _collect(rows, _unit(t), bar)
    finally:
        bar.close()
        _WORK.clear()
    timings["evaluation_s"] = time.perf_counter() - t0

    records = []
    for s in plan.scenes:
        rec = {"theta_int_deg": s.theta_int_deg, "target_azimuth_deg": s.target_azimuth_deg,
               "interferer_azimuth_deg": s.interferer_azimuth_deg}
        rec.update(rows[s.index])
        records.append(rec)
    df = pd.DataFrame.from_records(records)
    order = ["theta_int_deg", "target_azimuth_deg", "interferer_azimuth_deg"]
    chans = ["input"] + [channel_name(d) for d in plan.dims]
    cols = order + [column(c, m) for m in plan.metrics for c in chans]
    df = df[cols].sort_values(order, ascending=[False, True, True], kind="stable")
    df = df.reset_index(drop=True)

    curves = []
    for (lk, dim), d in designs.items():
        curves.append(pd.DataFrame({"freq_hz": d.freqs_hz, "dim": dim,
                                    "look_azimuth_deg": lk[0], "look_theta_deg": lk[1],
                                    "wng_db": d.wng_db, "di_db": d.di_db}))
    curves = pd.concat(curves, ignore_index=True)
    timings["total_s"] = time.perf_counter() - t_start
    info = {"ref_mic": m0, "ref_mic_position_m": np.asarray(head.mic_positions[m0]).tolist(),
            "n_samples": n, "duration_s": n / plan.fs, "n_mics": head.n_mics,
            "n_scenes": len(plan.scenes), "n_positions": len(rirs), "n_designs": len(designs),
            "rir_length": int(max(r.shape[1] for r in rirs.values())),
            "workers": workers, "quick": quick, "head": repr(head)[:200],
            "scenario_path": getattr(scenario, "path", None),
            "cache": {"dir": str(cache.directory) if cache.enabled else None,
                      "hits": cache.stats.hits, "misses": cache.stats.misses,
                      "by_kind": dict(cache.stats.by_kind)}}
    result = StudyResult(scenes=df, designs=designs, design_curves=curves, plan=plan,
                         timings=timings, info=info)
    if out_dir is not None:

        t0 = time.perf_counter()
        result.files = write_report(result, out_dir)
        timings["report_s"] = time.perf_counter() - t0
        timings["total_s"] = time.perf_counter() - t_start
    return result


def _collect(rows, res, bar):
    for idx, vals in res:
        rows[idx].update(vals)
    bar.update(len(res))


class _NoBar:
    def update(self, n=1):
        pass

    def close(self):
        pass


def _progress(total, enabled, desc):
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="scene-channel", leave=True, dynamic_ncols=True)
