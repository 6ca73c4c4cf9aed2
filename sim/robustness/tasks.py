"""One unit of the robustness sweep: a perturbation level and draw, every scene of the
study grid, every swept method at every WNG bound.

The room sees the perturbed array (microphones displaced, gains and phases mismatched,
self-noise added; the scenario's ``noise:`` fields rendered on it,
:mod:`sim.evaluate.noise_fields`); the designs use the nominal head, steered at the target direction
off by the level's DOA error. Per (scene, method, bound) the task returns the input and
output fwSegSNR (``input_db``, ``output_db``; every other metric of the scenario as
``input_<suffix>``, ``output_<suffix>``, :data:`sim.metrics.METRICS`) and two
directivity indices averaged over 300..5000 Hz (in dB): the design's own (nominal head,
design look) and the one it really has (the perturbed array's transfer functions, true
target direction). Scenes are scored by :func:`sim.evaluate.scenes.score_unit`, as in
the study.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from beamforming.beamformer import di_grid
from beamforming.fir import fir_filters, fir_freqs
from beamforming.measures import diffuse_matrix, directivity_index
from beamforming.registry import design_weights
from sim.cache import Cache
from sim.evaluate.designs import TransferMemo
from sim.evaluate.keys import room_description
from sim.evaluate.noise_fields import field_scales, plan_field
from sim.evaluate.plan import dry_signals, study_plan
from sim.evaluate.rirs import source_rirs
from sim.evaluate.scenes import (
    Channel,
    EvalInputs,
    SceneSources,
    Unit,
    dry_spectra,
    mic_renders,
    scene_sources,
    score_unit,
)
from sim.evaluate.tables import DI_BAND_HZ
from sim.head.base import frontmost_mic
from sim.scenario import derive_seed
from sim.scene import build_head, build_room
from sim.signals.mix import apply_mic_gains, mismatch_gains
from sim.signals.perturb import perturb_direction, perturb_mic_positions
from sim.signals.selfnoise import self_noise_std

__all__ = ["SweepWork", "level_task", "sweep_unit"]


@dataclass(frozen=True)
class SweepWork:
    """What every unit of a sweep reads: the scenario, the sweep, the speech length and
    the RIR cache directory."""

    scenario: object
    cfg: object
    quick: bool = True
    cache_dir: str | None = None


class _Nominal:
    """A worker process's nominal head and its transfer-matrix memo (one scenario's)."""

    key = None
    value = None

    @classmethod
    def of(cls, scenario) -> tuple:
        key = (scenario.head.model_dump_json(), int(scenario.fs))
        if cls.key != key:
            head = build_head(scenario)
            cls.key, cls.value = key, (head, TransferMemo(head))
        return cls.value


def _di_band(w, head, freqs, look, d, C):
    """Mean DI in dB over ``freqs``: ``d`` (F, N) look transfer, ``C`` (F, N, N)."""
    with np.errstate(all="ignore"):
        return float(np.mean(directivity_index(w, head, freqs, look, d=d, diffuse=C)))


def sweep_unit(work: SweepWork, unit: tuple) -> list[dict]:
    """:func:`level_task` of ``unit = (level index, draw)`` (the executor's form)."""
    return level_task(work.scenario, work.cfg, unit[0], unit[1], work.quick, work.cache_dir)


@dataclass
class _Array:
    """The array the room sees at one level and draw, and its scenes' inputs."""

    true_head: object
    gains: np.ndarray
    inputs: EvalInputs


def _perturbed_array(scenario, plan, level, seed, head, cache_dir) -> _Array:
    true_head = perturb_mic_positions(head, level.position_std_m, derive_seed(seed, "positions"))
    room = build_room(scenario, true_head)
    positions = [s.target_position for s in plan.scenes] + [
        p for s in plan.scenes for p in s.interferer_positions]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rirs = source_rirs(room, positions, cache=Cache(cache_dir),
                           room_params=room_description(scenario, true_head),
                           directivity=plan.source_directivity)
    gains = mismatch_gains(head.n_mics, level.mismatch, derive_seed(seed, "mismatch"))
    if gains is not None:
        rirs = {k: apply_mic_gains(np.asarray(r, float), gains) for k, r in rirs.items()}
    dry = dry_signals(plan)
    n = len(next(iter(dry.values())))
    stds = None
    if level.self_noise_snr_db is not None:
        stds = {}
        for s in plan.scenes:
            srcs = {s.target: s.target_position, **dict(s.interferers)}
            stds[s.index] = self_noise_std({k: dry[k] for k in srcs},
                                           {k: rirs[p] for k, p in srcs.items()},
                                           level.self_noise_snr_db, n)
    # the noise fields on the array the room sees (displaced microphones, their gains),
    # the same streams in every level and draw (seeded by the scenario, as in the study)
    field = plan_field(true_head, plan, n)
    scales = None if field is None else field_scales(plan, dry, rirs, n)
    if field is not None and gains is not None:
        field = apply_mic_gains(field, gains)
    metrics = ("fwsegsnr", *[m for m in plan.metrics if m not in ("fwsegsnr", "asr")])
    inputs = EvalInputs(rirs=rirs, firs={}, dry=dry, n=n, fs=plan.fs, metrics=metrics,
                        ref_mic=frontmost_mic(head), n_mics=head.n_mics, seed=seed,
                        noise_stds=stds, noise_tag="noise", noise_field=field,
                        field_scales=scales, spectra=dry_spectra(dry, rirs, plan.fir_length))
    inputs.mic_renders = mic_renders(inputs, scene_sources(plan.scenes))
    return _Array(true_head, np.ones(head.n_mics) if gains is None else gains, inputs)


def _scores(inputs: EvalInputs, s, channel: Channel) -> dict:
    """``{column: value}`` of scene ``s`` through ``channel`` (prefix ``input`` or
    ``output``), every metric of the run."""
    unit = Unit(channel, s.target, s.target_position, (SceneSources(s.index, s.interferers),))
    return score_unit(inputs, unit)[0].values


def level_task(scenario, cfg, level_index: int, draw: int, quick: bool = True,
               cache_dir=None) -> list[dict]:
    """Evaluate one (level, draw); returns one row per (scene, method, bound)."""
    level = cfg.levels[level_index]
    plan = study_plan(scenario, quick=quick)
    head, memo = _Nominal.of(scenario)
    methods = list(cfg.methods or scenario.beamformer.names)
    seed = derive_seed(scenario.seed, "robustness", level.name, int(draw))
    L, fs = plan.fir_length, plan.fs
    freqs = fir_freqs(L, fs)
    band = (freqs >= DI_BAND_HZ[0]) & (freqs <= DI_BAND_HZ[1])
    arr = _perturbed_array(scenario, plan, level, seed, head, cache_dir)
    inputs, true_head, g = arr.inputs, arr.true_head, arr.gains
    grid = di_grid(head)
    C_nom = memo.diffuse(freqs, grid)[band]
    # f > 0: the analytic-signal phase rotation of apply_mic_gains multiplies by e^{jp}
    C_true = diffuse_matrix(true_head.transfer(freqs[band], grid) * g, grid)
    rows = []
    for s in plan.scenes:
        inp = _scores(inputs, s, Channel("input"))
        look = perturb_direction(s.look, level.doa_error_deg, derive_seed(seed, "doa", s.index))
        d_nom = head.transfer(freqs[band], look)[:, 0]
        d_true = true_head.transfer(freqs[band], s.look)[:, 0] * g
        for m in methods:
            for wng in cfg.wng_db:
                w = design_weights(m, head, freqs, look, transfer=memo, wng_db=wng)
                inputs.firs[(s.index, m, wng)] = fir_filters(w, fs, L)
                out = _scores(inputs, s, Channel("output", (s.index, m, wng)))
                del inputs.firs[(s.index, m, wng)]
                rows.append({
                    "level": level.name, "draw": int(draw), "scene": int(s.index),
                    "theta_int_deg": s.theta_int_deg, "target_azimuth_deg": s.target_azimuth_deg,
                    "interferer_azimuth_deg": s.interferer_azimuth_deg, "method": m,
                    "wng_db": float(wng), **inp, **out,
                    "gain_db": out["output_db"] - inp["input_db"],
                    "di_design_db": _di_band(w[band], head, freqs[band], look, d_nom, C_nom),
                    "di_true_db": _di_band(w[band], true_head, freqs[band], s.look, d_true,
                                           C_true)})
    return rows
