"""Speed of a performance take end to end, and what the filters do to the real takes.

1. A 2-minute 60 fps Live Link Face CSV (7,200 frames, 61 channels; the real apfel take's rows,
   repeated, under 60 fps timecodes) is read, mapped onto the synthetic MetaHuman head and
   One-Euro filtered (``read_take`` + ``map_take``), against the issue's 0.3 s; beside it, the
   same read done the plain way (``csv`` module + ``float``) and with ``numpy.loadtxt``.
2. On every real Live Link Face take of ``tests/data/anim``: the share of the ARKit curves'
   energy above 8 Hz each filter removes, and the lag it adds at peaks (frames).

    .venv/bin/python benchmarks/bench_take.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import csv
import gzip
import io
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from dnarig.anim.clip import Clip
from dnarig.anim.filters import high_frequency_energy, one_euro, peak_lags, savgol
from dnarig.anim.mapping import map_take
from dnarig.exchange import read_take
from dnarig.rigs.synth import synthesize
from harness import median_seconds

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "anim"
BUDGET_S = 0.3


def two_minute_take(path: Path, frames: int = 7200, fps: int = 60) -> Path:
    """Write a ``frames``-row Live Link Face CSV at ``fps`` from the real apfel take's rows."""
    text = gzip.decompress((DATA / "llf_alexdjulin_apfel.csv.gz").read_bytes()).decode()
    header, *rows = [r for r in text.split("\n") if r]
    full = [r.split(",", 1)[1] for r in rows if not r.split(",", 2)[1] == "0"]
    out = [header]
    for k in range(frames):
        s, f = divmod(k, fps)
        out.append(f"10:{s // 60:02d}:{s % 60:02d}:{f:02d}.000,{full[k % len(full)]}")
    path.write_text("\n".join(out) + "\n")
    return path


def plain_read(path: Path) -> np.ndarray:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))[1:]
    return np.array([[float(v) for v in r[2:]] for r in rows if r[1] != "0"], np.float32)


def loadtxt_read(path: Path) -> np.ndarray:
    lines = path.read_text().split("\n")[1:]
    body = "\n".join(line.split(",", 2)[2] for line in lines if line.count(",") > 1)
    return np.loadtxt(io.StringIO(body), delimiter=",", dtype=np.float32)


def cpu_seconds(fn, repeat: int) -> float:
    """Median process CPU time of ``repeat`` calls after a warm-up: what the code costs on a shared
    machine, where wall time also counts other people's processes."""
    return median_seconds(fn, repeat, clock=time.process_time)


def speed(repeat: int) -> None:
    rig = synthesize("metahuman-head", seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        path = two_minute_take(Path(tmp) / "two_minutes.csv")
        take = read_take(path)
        assert take.frame_count == 7200 and len(take.names) == 61
        clip = map_take(take, rig)
        runs = {"read_take": lambda: read_take(path), "map_take": lambda: map_take(take, rig),
                "end to end": lambda: map_take(read_take(path), rig), "csv + float": lambda: plain_read(path),
                "numpy.loadtxt": lambda: loadtxt_read(path)}
        wall = {k: median_seconds(f, repeat) for k, f in runs.items()}
        cpu = {k: cpu_seconds(f, repeat) for k, f in runs.items()}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"2-minute 60 fps take (7,200 frames, 61 channels) -> {len(clip.names)} GUI controls of the synthetic "
          f"MetaHuman head; medians of {repeat}, load average {load:.1f} on {os.cpu_count()} cores")
    print("  figure                                             wall ms   CPU ms")
    notes = {"read_take": "read the CSV", "map_take": "resample, calibrate, map, One-Euro, clamp",
             "end to end": "read + map + filter", "csv + float": "baseline read: csv module + float",
             "numpy.loadtxt": "baseline read: numpy.loadtxt"}
    for k in runs:
        print(f"  {k:14s} {notes[k]:36s} {wall[k] * 1e3:8.1f} {cpu[k] * 1e3:8.1f}")
    print(f"  end to end vs the {BUDGET_S * 1e3:.0f} ms budget: {cpu['end to end'] * 1e3:.0f} ms CPU "
          f"({'OK' if cpu['end to end'] <= BUDGET_S else 'OVER'}), {wall['end to end'] * 1e3:.0f} ms wall")
    print(f"  read_take vs csv + float: {cpu['csv + float'] / cpu['read_take']:.1f}x faster; vs numpy.loadtxt: "
          f"{cpu['numpy.loadtxt'] / cpu['read_take']:.1f}x faster (CPU)")


def filters() -> None:
    paths = sorted(DATA.glob("llf_*.csv.gz")) + [DATA / "llv_dao.gesichter"]
    clips = []
    for p in paths:
        t = read_take(p).resample()
        clips.append(Clip(t.fps, t.names[:52], t.values[:, :52]))
    print(f"\nfilters on the ARKit curves of {len(clips)} real Live Link Face takes "
          f"({sum(c.frame_count for c in clips):,} frames):")
    print("  filter        energy > 8 Hz removed (mean / min over takes)   lag at peaks, frames (mean / median / p90, n)")
    for name, run in (("one-euro", one_euro), ("savgol", savgol)):
        removed, lags = [], []
        for clip in clips:
            out = run(clip).values
            raw = clip.values.astype(np.float64)
            removed.append(1 - high_frequency_energy(out, clip.fps) / high_frequency_energy(raw, clip.fps))
            lags.append(peak_lags(raw, out))
        lag = np.concatenate(lags)
        print(f"  {name:12s}  {np.mean(removed):6.1%} / {np.min(removed):6.1%}"
              f"{'':28s}{lag.mean():5.2f} / {np.median(lag):4.1f} / {np.percentile(lag, 90):4.1f}  ({len(lag)})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    speed(args.repeat)
    filters()


if __name__ == "__main__":
    main()
