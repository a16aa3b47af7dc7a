"""Cost of the sensor and actuator models (issue 21: <= 1.3x the ideal sampled run): the paper's 3c
in the sampled loop at 1 kHz (dt = 1 ms: one RK4 step per period, where the models weigh most),
ideal against every model on (16-bit encoder, position noise, filtered differenced velocity, a
sensor delay, actuator delay, bandwidth, torque noise, a torque limit), for each built-in
controller. Both measured here, in the same process, best of 7, no trace.

    .venv/bin/python benches/sensors.py
"""

from __future__ import annotations

import platform
import subprocess
import time

import nnadapt
from nnadapt.compare import for_controller

SAMPLED = {"sim__loop": "sampled", "sim__control_period": 0.001}
EVERY_MODEL = {
    "sensors": {"encoder_bits": 16, "position_noise": 1e-4, "velocity": "filtered", "velocity_cutoff": 100.0, "delay": 1},
    "actuators": {"delay": 1, "bandwidth": 200.0, "torque_noise": 0.05, "torque_limit": 200.0},
}


def best(sc, repeats: int = 7) -> float:
    nnadapt.simulate(sc, trace=False)  # warm
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        nnadapt.simulate(sc, trace=False)
        out.append(time.perf_counter() - t0)
    return min(out)


def cpu() -> str:
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main() -> None:
    base = nnadapt.load_scenario("3c").set(**SAMPLED)
    print(f"3c, sampled at 1 kHz, 40 s (40,000 periods), one thread; {cpu()}")
    print(f"{'controller':<18} {'ideal [ms]':>11} {'every model [ms]':>17} {'ratio':>7}")
    worst = 0.0
    for kind in ("nn_adaptive", "nn_adaptive_tuned", "pd", "computed_torque", "slotine_li", "lewis_nn"):
        ideal = for_controller(base, kind)
        real = ideal.set(**EVERY_MODEL)
        a, b = best(ideal), best(real)
        worst = max(worst, b / a)
        print(f"{kind:<18} {a * 1e3:>11.2f} {b * 1e3:>17.2f} {b / a:>7.3f}")
    print(f"worst ratio {worst:.3f} (target <= 1.3)")


if __name__ == "__main__":
    main()
