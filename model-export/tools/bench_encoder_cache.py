"""Per-step cost of the single-graph export against the two-graph one (audio encoder cached).

The old export ran the whole network, audio encoder included, at every DDIM step; the new one
runs `audio_context.onnx` once per window of a request and `denoiser.onnx` per step. Both are
timed here in onnxruntime (CPU) on the same random inputs, at the row counts the server sends
(`MAX_BATCH_ROWS` = 16 windows per call, fewer for short songs; one call per guidance half), with
old and new calls alternated so that load changes hit both alike; medians are printed as a
Markdown table (and the same ratio from each kind's fastest call, less sensitive to load), with the per-DDIM-step cost for b windows: two calls (conditional, unconditional)
plus, for the new export, the context graph amortised over the request's steps (b windows' context
plus one null row, divided by the steps).

    git show ed66877:server/models/salsa-mel-rhythm/denoiser.onnx > /tmp/single-graph.onnx
    cd model-export && PYTHONPATH=src .venv/bin/python tools/bench_encoder_cache.py /tmp/single-graph.onnx \\
        ../server/models/salsa-mel-rhythm --threads 1
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

from duodance_train.constants import PAIR_DIMS, WINDOW_FRAMES
from duodance_train.sampler import ort_denoiser


def session(path: Path, threads: int) -> ort.InferenceSession:
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old_graph", type=Path, help="single-graph denoiser.onnx (x_t, timestep, audio, audio_mask → x0)")
    parser.add_argument("model_dir", type=Path, help="two-graph model directory of the same weights")
    parser.add_argument("--rows", default="1,11,16", help="windows per call (1: a 5 s clip, 11: 30 s, 16: the server's cap)")
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--threads", type=int, default=1, help="ORT intra-op threads (the server's default is 1)")
    args = parser.parse_args()

    manifest = json.loads((args.model_dir / "manifest.json").read_text())
    steps, dims = manifest["sampler"]["steps"], manifest["features"]["dims"]
    graphs = manifest["graphs"]
    old = session(args.old_graph, args.threads)
    new = ort_denoiser(args.model_dir / graphs["audio_context"]["file"], args.model_dir / graphs["denoiser"]["file"], args.threads)
    print(f"model {manifest['version']}, {steps} DDIM steps, onnxruntime {ort.__version__}, {args.threads} thread(s), "
          f"{os.cpu_count()} CPUs ({platform.processor() or platform.machine()}), {args.repeats} alternated repeats, "
          f"load average before: {os.getloadavg()[0]:.1f}")
    print()
    print("| windows per call | old graph ms/call | new step graph ms/call | context graph ms (once per request) "
          "| per DDIM step, old ms | per DDIM step, new ms (incl. amortised context) | new / old | new / old from the fastest calls "
          "| max abs x0 old vs new |")
    print("|---|---|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    null_context_s = None
    for rows in [int(r) for r in args.rows.split(",")]:
        x_t = rng.standard_normal((rows, WINDOW_FRAMES, PAIR_DIMS), dtype=np.float32)
        timestep = np.full(rows, 500, np.int64)
        audio = rng.standard_normal((rows, WINDOW_FRAMES, dims), dtype=np.float32)
        mask = np.ones(rows, np.float32)
        old_call = lambda: old.run(["x0"], {"x_t": x_t, "timestep": timestep, "audio": audio, "audio_mask": mask})[0]  # noqa: E731
        context = new.encode_audio(audio, mask)
        new_call = lambda: new.denoise(x_t, timestep, context)  # noqa: E731
        context_call = lambda: new.encode_audio(audio, mask)  # noqa: E731
        difference = float(np.abs(old_call() - new_call()).max())  # also the warm-up
        context_call()
        times = {"old": [], "new": [], "context": []}
        for repeat in range(args.repeats):
            order = [("old", old_call), ("new", new_call), ("context", context_call)]
            for name, fn in order if repeat % 2 == 0 else order[::-1]:
                times[name].append(timed(fn))
        old_s, new_s, context_s = (statistics.median(times[k]) for k in ("old", "new", "context"))
        if rows == 1:
            null_context_s = context_s
        null_s = null_context_s if null_context_s is not None else context_s / rows
        per_step_old = 2 * old_s
        per_step_new = 2 * new_s + (context_s + null_s) / steps
        fastest = (2 * min(times["new"]) + (min(times["context"]) * (1 + 1 / rows)) / steps) / (2 * min(times["old"]))
        print(f"| {rows} | {1e3 * old_s:.1f} | {1e3 * new_s:.1f} | {1e3 * context_s:.1f} | {1e3 * per_step_old:.1f} "
              f"| {1e3 * per_step_new:.1f} | {per_step_new / per_step_old:.2f} | {fastest:.2f} | {difference:.1e} |", flush=True)
    print()
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
