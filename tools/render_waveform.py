"""Render docs/waveform.png: a few milliseconds of the parallel port's step/dir pins
from `deltakins run gcode/standard_cycle.ngc --config configs/parport.ini --vcd ...`,
around a reversal of joint 0, as GTKWave would show them."""
import sys
import tempfile
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from deltakins.run import run_program  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from test_stepdir import read_vcd  # noqa: E402


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        vcd = Path(tmp) / "cycle.vcd"
        run_program(ROOT / "gcode" / "standard_cycle.ngc", ROOT / "configs" / "parport.ini", vcd=str(vcd))
        waves = read_vcd(vcd)
    # the reversal of joint 0 with the most steps of it around it: 10 ms either side
    # (the speed goes through zero there: the steps thin out towards it)
    dir_times = waves["parport.0.pin_02_out"][0][1:]
    dir_times = dir_times[dir_times > 20_000_000]
    steps = waves["parport.0.pin_03_out"][0]
    busiest = max(dir_times, key=lambda d: np.count_nonzero(np.abs(steps - d) < 10_000_000))
    t0 = int(busiest) - 10_000_000
    t1 = t0 + 20_000_000
    pins = [(3, "j0 step"), (2, "j0 dir"), (5, "j1 step"), (4, "j1 dir"), (7, "j2 step"), (6, "j2 dir"),
            (14, "vacuum")]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    for row, (pin, label) in enumerate(pins):
        times, levels = waves[f"parport.0.pin_{pin:02d}_out"]
        k = np.searchsorted(times, t0, side="right") - 1
        t = np.concatenate([[t0], times[(times > t0) & (times < t1)], [t1]])
        v = np.concatenate([[levels[max(k, 0)]], levels[(times > t0) & (times < t1)]])
        v = np.concatenate([v, v[-1:]])
        y = len(pins) - 1 - row
        ax.step((t - t0) * 1e-3, y + 0.7 * v, where="post", lw=0.9)
        ax.text(-200, y + 0.35, f"pin {pin:2d}  {label}", ha="right", va="center", fontsize=8,
                family="monospace")
    ax.set_xlim(0, (t1 - t0) * 1e-3)
    ax.set_yticks([])
    ax.set_xlabel(f"µs after t = {t0 * 1e-9:.3f} s")
    ax.set_title("parport.0 during standard_cycle.ngc (base period 20 µs, step pulses 2 µs)", fontsize=9)
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "waveform.png", dpi=110)


if __name__ == "__main__":
    main()
