"""Draw docs/figures/lqr_step.png: the paper's Fig. 3 step response under the LQR autopilot.

From rest at the origin to x = 2 m, y = 1 m (depth 0, yaw 0) with the default vehicle and
weights: position with the 2 % bands and the settling time, depth (in millimetres, so the
transient excursion shows), roll/pitch/yaw, body velocities and each thruster's thrust.

    python docs/make_lqr_step.py [OUT.png]

The tests run it (into a temporary folder), so it cannot rot. matplotlib is imported here
only, lazily, with the Agg backend.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from acomms_sim.agent.vehicle_info import step_response

DEFAULT_OUT = Path(__file__).resolve().parent / "figures" / "lqr_step.png"


def main(out: Path = DEFAULT_OUT) -> Path:
    """Compute the step response and write the figure to ``out``; returns ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    step = step_response()
    t, x, thrust = step.t, step.x, step.thrust
    ts = step.settling_time_s
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    ax = axes[0, 0]
    for i, name, colour in ((0, "x", "C0"), (1, "y", "C1")):
        ref = step.x_ref[i]
        ax.plot(t, x[:, i], color=colour, label=f"{name}")
        ax.axhline(ref, color=colour, lw=0.6, ls=":")
        ax.fill_between(t, ref * 0.98, ref * 1.02, color=colour, alpha=0.15, lw=0)
    ax.axvline(ts, color="k", lw=0.8, ls="--", label=f"settled, {ts:.2f} s")
    ax.set_ylabel("position, m")
    ax.set_title("Position (2 % bands shaded)")
    ax.legend(loc="lower right")

    ax = axes[0, 1]
    ax.plot(t, x[:, 2] * 1e3, color="C2")
    ax.axhline(0.0, color="k", lw=0.6, ls=":")
    ax.set_ylabel("z, mm (up)")
    peak = x[np.argmax(np.abs(x[:, 2])), 2]
    ax.set_title(f"Depth: transient excursion of {peak * 1e3:+.2f} mm, returns")

    ax = axes[1, 0]
    for i, name in ((3, "roll"), (4, "pitch"), (5, "yaw")):
        ax.plot(t, np.degrees(x[:, i]), label=name)
    ax.set_ylabel("angle, deg")
    ax.set_title("Attitude")
    ax.legend(loc="upper right")

    ax = axes[1, 1]
    for i, name in ((6, "u"), (7, "v"), (8, "w")):
        ax.plot(t, x[:, i], label=name)
    ax.set_ylabel("body velocity, m/s")
    ax.set_title("Linear velocities")
    ax.legend(loc="upper right")

    ax = axes[2, 0]
    for i, name in ((9, "p"), (10, "q"), (11, "r")):
        ax.plot(t, np.degrees(x[:, i]), label=name)
    ax.set_ylabel("body rate, deg/s")
    ax.set_xlabel("time, s")
    ax.set_title("Angular velocities")
    ax.legend(loc="upper right")

    ax = axes[2, 1]
    for k in range(thrust.shape[1]):
        ax.step(t[:-1], thrust[:, k], where="post", lw=0.9, label=f"T{k + 1}")
    ax.set_ylabel("delivered thrust, N")
    ax.set_xlabel("time, s")
    ax.set_title("Thrusters (1-2 surge, 3-4 sway, 5-8 heave)")
    ax.legend(loc="center right", ncol=2, fontsize="small")

    fig.suptitle("LQR step from rest to x = 2 m, y = 1 m (paper Fig. 3), default weights")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


if __name__ == "__main__":
    print(main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT))
