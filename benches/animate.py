"""Animation benchmark: ``lfsmc animate`` with its defaults on a 5-robot wedge.

    python benches/animate.py              # a 60 s run and a 600 s run, GIF and MP4
    python benches/animate.py --quick      # the 60 s run, GIF only

Each case runs ``lfsmc animate RUN.npz --out FILE`` (the console script's own code path,
defaults for the format: docs/animation.md) in a fresh process and reports its wall time,
its peak resident set size (the child's own ``ru_maxrss``), the frames and the file's size, and
the frames drawn a second by the drawing alone (:class:`lfsmc.animate.Scene`, no writer).
The run is ``lfsmc formation wedge --n 5 --spacing 0.3`` on the paper's scenario (a 60 s run
of 12,001 samples), and the same for 600 s. Not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import lfsmc
from lfsmc.animate import DEFAULTS, Scene, frame_times
from lfsmc.formation import formation


def run_file(folder: Path, t_final: float) -> Path:
    path = folder / f"wedge5_{t_final:g}s.npz"
    lfsmc.simulate(formation("wedge", 5, 0.3, base=lfsmc.Scenario.paper().with_value("sim.t_final", t_final))).save(
        path
    )
    return path


CHILD = """
import resource, sys
from lfsmc.cli import main
code = main(sys.argv[1:])
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)
sys.exit(code)
"""


def animate(run: Path, out: Path) -> dict:
    """One ``lfsmc animate`` in a fresh process (the console script's main): wall time, peak
    RSS, frames, file size."""
    began = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, "animate", str(run), "--out", str(out)],
        capture_output=True,
        text=True,
        check=True,
    )
    wall = time.perf_counter() - began
    peak_kb = int(proc.stderr.split()[-1])
    frames = int(proc.stdout.split(": ")[1].split(" frames")[0])
    return {
        "file": out.name,
        "frames": frames,
        "wall_s": round(wall, 2),
        "frames_per_s": round(frames / wall, 1),
        "peak_rss_mb": round(peak_kb / 1024, 1),
        "size_mb": round(out.stat().st_size / 1e6, 2),
    }


def drawing_rate(run: Path, suffix: str) -> float:
    """Frames drawn a second by the Scene alone, the format's default frame rate and size."""
    result = lfsmc.SimulationResult.load(run)
    fps, dpi = DEFAULTS[suffix]
    duration = float(result.t[-1])
    scene = Scene(result, frame_times(duration, fps, 1.0), speed=1.0, trail=None, dpi=dpi)
    began = time.perf_counter()
    n = sum(1 for _ in scene.frames())
    return round(n / (time.perf_counter() - began), 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the 60 s run, GIF only")
    args = parser.parse_args()
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rows = []
        for t_final in (60.0,) if args.quick else (60.0, 600.0):
            run = run_file(folder, t_final)
            for suffix in (".gif",) if args.quick else (".gif", ".mp4"):
                row = {"run_s": t_final, **animate(run, folder / f"out{suffix}")}
                if t_final == 60.0:
                    row["drawn_frames_per_s"] = drawing_rate(run, suffix)
                rows.append(row)
                print(json.dumps(row))
    print(f"# load {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
