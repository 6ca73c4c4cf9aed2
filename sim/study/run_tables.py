"""The tables of a study run assembled from its repetitions: the scene table
(:func:`scene_table`, the report's column order), the design curves (WNG and DI per
frequency), the per-utterance recognition, the run information and the speech
manifest."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from sim.evaluate.asr import asr_columns, utterance_table
from sim.evaluate.keys import direction_key
from sim.evaluate.pipeline import PerScene
from sim.evaluate.plan import StudyPlan, column, speech_manifest
from sim.evaluate.scenes import EvalInputs
from sim.study.stages import AsrSetup, StudySetup

__all__ = ["scene_table", "repetitions_table", "design_curves", "utterances_table",
           "run_info", "write_speech_manifest"]


def repetitions_table(reps: list) -> pd.DataFrame:
    """The scene tables of the repetitions, one below the other, ``repetition`` first."""
    df = pd.concat([scene_table(rep.plan, rep.rows).assign(repetition=rep.plan.repetition)
                    for rep in reps], ignore_index=True)
    df.insert(0, "repetition", df.pop("repetition"))
    return df


def scene_table(plan: StudyPlan, rows: dict) -> pd.DataFrame:
    """One row per scene, in the report's column order and sorting."""
    records = []
    for s in plan.scenes:
        rec = {"theta_int_deg": s.theta_int_deg, "target_azimuth_deg": s.target_azimuth_deg,
               "interferer_azimuth_deg": s.interferer_azimuth_deg}
        rec.update(rows[s.index])
        records.append(rec)
    df = pd.DataFrame.from_records(records)
    order = ["theta_int_deg", "target_azimuth_deg", "interferer_azimuth_deg"]
    chans = ["input"] + list(plan.methods)
    cols = order + [column(c, m) for m in plan.metrics if m != "asr" for c in chans]
    cols += [f"{c}_{k}_db" for k in ("drr", "c50") for c in chans]
    if "asr" in plan.metrics:
        cols += asr_columns(plan.methods)
    df = df[cols].sort_values(order, ascending=[False, True, True], kind="stable")
    return df.reset_index(drop=True)


def design_curves(designs: dict, scene_des: dict) -> pd.DataFrame:
    """WNG and DI per frequency of every design; the per-scene designs averaged (in dB)
    over the scenes of each look."""
    curves = []
    for (lk, m), d in designs.items():
        curves.append(_curve(d.freqs_hz, m, lk, d.wng_db, d.di_db))
    groups: dict = {}
    for (_, m), d in scene_des.items():
        groups.setdefault((direction_key(d.look), m), []).append(d)
    for (lk, m), ds in groups.items():
        curves.append(_curve(ds[0].freqs_hz, m, lk, np.mean([d.wng_db for d in ds], axis=0),
                             np.mean([d.di_db for d in ds], axis=0)))
    return pd.concat(curves, ignore_index=True)


def _curve(freqs, method, lk, wng, di) -> pd.DataFrame:
    return pd.DataFrame({"freq_hz": freqs, "method": method, "look_azimuth_deg": lk[0],
                         "look_theta_deg": lk[1], "wng_db": wng, "di_db": di})


def run_info(setup: StudySetup, inputs: EvalInputs, n_designs: int, per: PerScene,
              asr: AsrSetup | None, quick: bool) -> dict:
    plan, head, cache = setup.plan, setup.head, setup.cache
    m0, n = inputs.ref_mic, inputs.n
    info = {"ref_mic": m0, "ref_mic_position_m": np.asarray(head.mic_positions_m[m0]).tolist(),
            "n_samples": n, "duration_s": n / plan.fs, "n_mics": head.n_mics,
            "n_scenes": len(plan.scenes), "n_positions": len(inputs.rirs),
            "n_designs": n_designs,
            "rir_length": int(max(r.shape[1] for r in inputs.rirs.values())),
            "workers": setup.workers, "quick": quick, "head": repr(head)[:200],
            "repetitions": plan.repetitions, "reference": plan.reference,
            "scenario_path": getattr(setup.scenario, "path", None),
            "cache": {"dir": str(cache.directory) if cache.enabled else None,
                      "hits": cache.stats.hits, "misses": cache.stats.misses,
                      "by_kind": dict(cache.stats.by_kind)}}
    # only where used, so that the default study's run_info keeps its keys
    if per.methods:
        info["scene_methods"] = list(per.methods)
    if plan.reference == "direct":
        info["reference_early_s"] = plan.reference_early_s
    if plan.self_noise_snr_db is not None:
        info["self_noise_snr_db"] = plan.self_noise_snr_db
    if asr is not None:
        info["asr_utterances_per_signal"] = {k: len(v) for k, v in asr.utterances.items()}
    return info


def utterances_table(reps: list, looks: list) -> pd.DataFrame | None:
    """The per-utterance scores of every repetition (and look), or None."""
    if reps[0][looks[0]].asr is None:
        return None
    parts = []
    for rep in reps:
        for look in looks:
            r = rep[look]
            t = utterance_table(r.plan, r.rows, r.asr.utterances)
            t.insert(0, "repetition", r.plan.repetition)
            if looks != ["oracle"]:          # as in the scene table (looks_table)
                t.insert(4, "look", look)
            parts.append(t)
    return pd.concat(parts, ignore_index=True)


def write_speech_manifest(plan: StudyPlan, out_dir) -> Path:
    """``<out_dir>/speech_manifest.csv``: every utterance of every repetition's dry
    signals (:func:`sim.evaluate.plan.speech_manifest`); returns its path."""
    path = Path(out_dir) / "speech_manifest.csv"
    speech_manifest(plan).to_csv(path, index=False, float_format="%.6f")
    return path
