"""One readable figure of a flight: top-down track with home and waypoints, altitude with mode
bands, attitude, rates or velocity, rotor outputs and battery (whatever the log has)."""

from __future__ import annotations

from pathlib import Path

from sitl.output.flightlog import FlightData

MODE_COLOURS = {"Hold": "#dbe9f6", "Takeoff": "#e5f5e0", "Land": "#fde0dd", "Return": "#fee6ce",
                "Mission": "#efedf5", "Offboard": "#fff7bc", "Position": "#f0f0f0"}


def _mode_bands(ax, data: FlightData, t_end: float) -> None:
    for k, (t0, name) in enumerate(data.modes):
        t1 = data.modes[k + 1][0] if k + 1 < len(data.modes) else t_end
        ax.axvspan(t0, t1, color=MODE_COLOURS.get(name, "#f7f7f7"), lw=0, zorder=0)
        ax.text(t0, 1.0, f" {name}", transform=ax.get_xaxis_transform(), fontsize=7,
                va="top", ha="left", color="#555555")


def plot_flight(data: FlightData, path: str | Path, title: str = "") -> FlightData:
    """Draw data into one PNG at path; returns the data it was drawn from."""
    from sitl.extras import require

    matplotlib = require("matplotlib", "plot", "plotting")   # an optional extra
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = ["alt"] + [name for name, series in (
        ("att", data.attitude), ("vel", data.velocity), ("rates", data.rates),
        ("rotors", data.rotors), ("battery", data.battery)) if series is not None]
    fig = plt.figure(figsize=(12, 2.3 * max(3, len(panels))), layout="constrained")
    grid = fig.add_gridspec(len(panels), 2, width_ratios=(1, 1.6))
    t = data.track[:, 0]
    t_end = float(t[-1])
    top = fig.add_subplot(grid[:, 0])
    top.plot(data.track[:, 2], data.track[:, 1], lw=1.5, color="#3182bd", label="track")
    top.plot(*data.home_ned[[1, 0]], marker="H", ms=11, color="#31a354", ls="", label="home")
    if len(data.waypoints_ned):
        top.plot(data.waypoints_ned[:, 1], data.waypoints_ned[:, 0], "o--", color="#e6550d",
                 ms=6, lw=0.8, label="waypoints")
    top.set_xlabel("east (m)")
    top.set_ylabel("north (m)")
    top.set_aspect("equal", adjustable="datalim")
    top.grid(alpha=0.3)
    top.legend(fontsize=8)
    top.set_title("top-down track")
    axes = {}
    for k, name in enumerate(panels):
        ax = fig.add_subplot(grid[k, 1], sharex=axes.get("alt"))
        axes[name] = ax
        ax.grid(alpha=0.3)
        _mode_bands(ax, data, t_end)
    axes["alt"].plot(t, -data.track[:, 3], color="#3182bd")
    axes["alt"].set_ylabel("altitude (m)")
    labelled = (("att", data.attitude, ("roll", "pitch", "yaw"), "attitude (rad)"),
                ("vel", data.velocity, ("vn", "ve", "vd"), "velocity (m/s)"),
                ("rates", data.rates, ("wx", "wy", "wz"), "body rates (rad/s)"))
    for name, series, labels, unit in labelled:
        if series is not None:
            for j, label in enumerate(labels):
                axes[name].plot(series[:, 0], series[:, j + 1], lw=1, label=label)
            axes[name].set_ylabel(unit)
            axes[name].legend(fontsize=7, loc="upper right", ncol=3)
    if data.rotors is not None:
        for j in range(1, data.rotors.shape[1]):
            axes["rotors"].plot(data.rotors[:, 0], data.rotors[:, j], lw=0.8, label=f"{j}")
        axes["rotors"].set_ylabel(f"rotors ({data.rotor_unit})")
        axes["rotors"].legend(fontsize=7, loc="upper right", ncol=4)
    if data.battery is not None:
        axes["battery"].plot(data.battery[:, 0], data.battery[:, 1], color="#756bb1")
        axes["battery"].set_ylabel("battery (%)")
    axes[panels[-1]].set_xlabel("t (s)")
    fig.suptitle(title or Path(data.source).name)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return data
