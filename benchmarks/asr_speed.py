#!/usr/bin/env python
"""Time the metric ``asr`` adds to the study, next to the time fwSegSNR takes.

Both metrics score the same signals of the study, measured side by side in this
process (one process each, no pool): every scene of ``--target-azimuth`` (default
90 deg: 12 scenes of the default grid) through every channel (input and each method),

* fwSegSNR as the study computes it: one reference analysis per (target, channel)
  (:class:`sim.metrics.FwSegSnrReference`), then one score per mixture;
* ASR as the study computes it: the target alone per (target, channel) (the ceiling),
  then every mixture (:func:`sim.signals.asr.asr_score`: pocketsphinx on each utterance).

Rendering the signals is not timed (the study shares it between the metrics).
Prints both times, their ratio, the audio recognised and the recogniser's speed.

Usage::

    python benchmarks/asr_speed.py [SCENARIO] [--quick] [--target-azimuth 90]
        [--duration S]

Run it from the repository root.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from sim.cache import Cache  # noqa: E402
from sim.evaluate.asr import study_utterances  # noqa: E402
from sim.evaluate.designs import design_beamformers  # noqa: E402
from sim.evaluate.keys import direction_key, room_description  # noqa: E402
from sim.evaluate.plan import dry_signals, study_plan  # noqa: E402
from sim.evaluate.rirs import apply_mismatch, source_rirs  # noqa: E402
from sim.evaluate.scoring import effective_response, render  # noqa: E402
from sim.head.base import frontmost_mic  # noqa: E402
from sim.metrics import FwSegSnrReference  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.scene import build_head, build_room  # noqa: E402
from sim.signals.asr import asr_score, direct_path_delay  # noqa: E402


def signals(scenario, quick, azimuth, duration):
    """``[(channel, target image, [mixtures], delay)]`` and the target's utterances."""
    plan = study_plan(scenario, quick=quick)
    if duration is not None:
        plan.duration_s = float(duration)
    plan.scenes = [s for s in plan.scenes if abs(s.target_azimuth_deg - azimuth) < 1e-6]
    if not plan.scenes:
        sys.exit(f"error: --target-azimuth {azimuth:g}: no scene of the scenario has it")
    cache = Cache()
    head = build_head(scenario)
    look = plan.scenes[0].look
    designs = design_beamformers(head, [look], plan.methods, fs=plan.fs, cache=cache,
                                 length=plan.fir_length, method_params=plan.method_params)
    room = build_room(scenario, head)
    tpos = plan.scenes[0].target_position
    positions = [tpos] + [p for s in plan.scenes for p in s.interferer_positions]
    rirs = source_rirs(room, positions, cache=cache,
                       room_params=room_description(scenario, head),
                       directivity=plan.source_directivity)
    rirs = apply_mismatch(rirs, head.n_mics, plan.mismatch, plan.seed)
    dry = dry_signals(plan)
    n = len(next(iter(dry.values())))
    m0 = frontmost_mic(head)
    target = plan.scenes[0].target

    def response(channel, key):
        if channel == "input":
            return rirs[key][m0]
        return effective_response(rirs[key], designs[(direction_key(look), channel)].fir)

    out = []
    for channel in ["input", *plan.methods]:
        resp = response(channel, tpos)
        y_t = render(dry[target], resp, n)
        mixes = []
        for s in plan.scenes:
            y = y_t.copy()
            for name, key in s.interferers:
                y += render(dry[name], response(channel, key), n)
            mixes.append(y)
        out.append((channel, y_t, mixes, direct_path_delay(resp)))
    utts = study_utterances(plan, n, max(d for *_, d in out))[target]
    return plan, out, utts


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "two_speaker.yaml"))
    p.add_argument("--quick", action="store_true", help="speech.quick_duration_s of speech")
    p.add_argument("--target-azimuth", type=float, default=90.0, help="deg (default 90)")
    p.add_argument("--duration", type=float, default=None, help="speech seconds (override)")
    a = p.parse_args(argv)
    plan, sigs, utts = signals(load_scenario(a.scenario), a.quick, a.target_azimuth,
                               a.duration)
    fs = plan.fs
    n_sig = sum(1 + len(m) for _, _, m, _ in sigs)

    t0 = time.perf_counter()
    for _, y_t, mixes, _ in sigs:
        ref = FwSegSnrReference(y_t, fs)
        for y in mixes:
            ref.score(y)
    t_fw = time.perf_counter() - t0

    t0 = time.perf_counter()
    for _, y_t, mixes, delay in sigs:
        asr_score(y_t, fs, utts, delay=delay)
        for y in mixes:
            asr_score(y, fs, utts, delay=delay)
    t_asr = time.perf_counter() - t0

    audio_s = n_sig * sum(u.stop - u.start for u in utts) / fs
    print(f"{plan.name}: target azimuth {a.target_azimuth:g} deg, {len(sigs[0][2])} scenes x "
          f"{len(sigs)} channels, {plan.duration_s:g} s of speech, {len(utts)} utterances "
          f"per signal; one process each")
    print(f"  fwSegSNR (reference analysis + scores): {t_fw:8.2f} s")
    print(f"  asr (target alone + mixtures):         {t_asr:8.2f} s   ({audio_s:.0f} s of "
          f"speech recognised, {audio_s / t_asr:.1f}x real time)")
    print(f"  ratio asr / fwSegSNR: {t_asr / t_fw:.1f}  (goal: <= 1)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
