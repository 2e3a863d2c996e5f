"""``Estimate.plot()``: matplotlib is an optional dependency, imported only here."""

from __future__ import annotations

ANGLES = (("roll_deg", "roll_std_deg"), ("pitch_deg", "pitch_std_deg"), ("yaw_deg", "yaw_std_deg"))

#: The initial attitude is shown by its σ in degrees, the sensor parameters by their relative
#: σ, as report.svg's panel (d) does.
INITIAL_ATTITUDE = ("roll0", "pitch0", "yaw0")


def plot_estimate(estimate, fig=None):
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "Estimate.plot() needs matplotlib: pip install 'telemark[plot]'"
        ) from e
    if fig is None:
        fig = plt.figure(figsize=(10, 9), layout="constrained")
    angles, sigma, consistency = fig.subplots(3, 1, height_ratios=(2, 1, 1))
    a = estimate.attitude
    t = a["time_s"]
    for value, std in ANGLES:
        line = angles.plot(t, a[value], label=value.removesuffix("_deg"))[0]
        angles.fill_between(
            t, a[value] - a[std], a[value] + a[std], color=line.get_color(), alpha=0.25, linewidth=0
        )
    if estimate.takeoff_s is not None:
        angles.axvline(estimate.takeoff_s, color="0.4", linestyle="--", label="take-off")
    angles.set_xlabel("time (s)")
    angles.set_ylabel("angle (deg), ±1σ")
    angles.set_title("(a) attitude with its achievable 1σ")
    angles.legend(loc="best")

    p = estimate.parameters.dropna(subset=["std"])
    shown = [
        (row.name, row.std if row.name in INITIAL_ATTITUDE else row.rel_std)
        for row in p.itertuples()
        if row.name in INITIAL_ATTITUDE or row.rel_std == row.rel_std  # not NaN
    ]
    names = [n for n, _ in shown]
    sigma.bar(range(len(shown)), [s for _, s in shown], color="tab:blue")
    sigma.set_xticks(range(len(shown)), names, rotation=60, ha="right", fontsize=8)
    sigma.set_yscale("log")
    sigma.set_ylabel("σ: deg (initial attitude), relative (others)")
    sigma.set_title("(d) Cramér-Rao σ of the parameters")
    _consistency(consistency, estimate.consistency)
    fig.suptitle(f"telemark estimate: {estimate.status} after {estimate.iterations} iterations")
    return fig


def _consistency(ax, table):
    """Panel (f): per noise class the mean normalised innovation squared as a dot on its band,
    red outside it (the pseudo attitude normally lies below its band: its σ is a floor)."""
    y = range(len(table))
    ax.hlines(y, table["lower"], table["upper"], color="0.7", linewidth=6)
    colours = ["tab:green" if w else "tab:red" for w in table["within"]]
    ax.scatter(table["mean"], y, color=colours, zorder=3)
    ax.set_yticks(y, table["class"])
    ax.set_xscale("log")
    ax.set_xlabel("mean normalised innovation squared per degree of freedom")
    ax.set_title("(f) consistency: each class on its band")
