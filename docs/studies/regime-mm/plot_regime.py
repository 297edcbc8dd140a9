"""docs/figures/regime.png from a regime study's study.csv (surface tension x alpha x
replicas, the paper-mm drum) and the 10 um small study's: accretion and erosion per
rotation (the crossing counts N_g+ and N_g- over the horizon, and the distinct ones)
against the bond number kappa R / (m g) of two d_min spheres, 10.9 at Table 1's 0.072 N/m
and 1 mm (docs/reproduction.md), proportional to the surface tension and to d_min^-2.

    python plot_regime.py REGIME_STUDY_CSV[,MORE_CSV...] TABLE1_SMALL_STUDY_CSV OUT_PNG [TABLE1_DIR] [SCALE_STUDY_CSV]

("-" for TABLE1_DIR leaves it out and still reads SCALE_STUDY_CSV.)

REGIME_STUDY_CSV: one study.csv or several, comma-separated (the regime map and its
refinement at alpha 1, docs/studies/regime-fine), merged by surface tension and alpha.

TABLE1_DIR: the 5000-particle 10 um study's folder (docs/studies/paper-table1), whose
runs' granule.csv records (`<run>.granule.csv`, alpha in the name) are drawn at the
horizon they have reached.

SCALE_STUDY_CSV: a study of Table 1 itself at other d_min (docs/studies/scale-mm: bed.d_min x
alpha x replicas), drawn at its bond number 10.9 (1 mm / d_min)^2, where the Stokes
number falls with the size too (as d_min^1.5) instead of staying at 1 mm's.
"""
import glob
import os
import re
import csv
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

BOND_MM = 10.9  # Table 1 at d_min = 1 mm
BOND_10UM = 1.1e5  # Table 1 at d_min = 10 um
FLOOR = 0.3  # a rate of 0 (no erosion over the horizon) is drawn here on the log axis


def finals(paths):
    """Each run's last row, over the study.csv files in `paths` (comma-separated)."""
    last = {}
    for path in paths.split(","):
        with open(path) as f:
            for row in csv.DictReader(f):
                last[(path, row["run"])] = row
    return last.values()


def rates(rows, key):
    """(swept value, alpha) -> lists of per-rotation rates of each run."""
    out = defaultdict(lambda: defaultdict(list))
    for r in rows:
        rot = float(r["rotations"])
        k = (float(r[key]) if key else None, float(r.get("bed.size_ratio", "nan")))
        for c in ["accreted", "eroded", "accreted_distinct", "eroded_distinct"]:
            v = r.get(c, "nan")
            out[k][c].append(float(v) / rot if v not in ("", "NaN", "nan") else float("nan"))
        out[k]["n_g"].append(float(r["n_g"]))
    return out


def mean_se(xs):
    n = len(xs)
    m = sum(xs) / n
    if n < 2:
        return m, 0.0
    var = sum((x - m) ** 2 for x in xs) / (n - 1)
    return m, (var / n) ** 0.5


def table1_runs(folder):
    """alpha -> (rotations reached, N_g+ and N_g- per rotation) of each run's last sample."""
    out = {}
    for path in sorted(glob.glob(os.path.join(folder, "*.granule.csv"))):
        alpha = float(re.search(r"size_ratio=([0-9.]+)", os.path.basename(path)).group(1))
        with open(path) as f:
            last = list(csv.DictReader(f))[-1]
        rot = float(last["rotations"])
        out[alpha] = (rot, float(last["accreted"]) / rot, float(last["eroded"]) / rot)
    return out


def lines(ax, data, keys, bond, style, label):
    """N_g+ (filled, solid) and N_g- (open, dashed) per rotation of `data`'s `keys` at their
    bond numbers; `label` has a {} for which."""
    col, mk = style
    for c, ls, lab in [("accreted", "-", "N_g+"), ("eroded", "--", "N_g-")]:
        ms = [mean_se(data[k][c]) for k in keys]
        ax.errorbar(bond, [max(m, FLOOR) for m, _ in ms], yerr=[s for _, s in ms], color=col, marker=mk, ls=ls,
                    mfc=col if c == "accreted" else "white", capsize=3, label=label.format(lab))


def main(regime_csv, small_csv, out_png, table1_dir=None, scale_csv=None):
    reg = rates(finals(regime_csv), "liquid.surface_tension")
    small = rates(finals(small_csv), None)
    fig, ax = plt.subplots(figsize=(8, 7))
    styles = {1.0: ("tab:blue", "o"), 5.0: ("tab:red", "s")}
    for alpha in (1.0, 5.0):
        keys = sorted(k for k in reg if k[1] == alpha)
        lines(ax, reg, keys, [BOND_MM * k[0] / 0.072 for k in keys], styles[alpha], f"1 mm, alpha {alpha:g}: {{}} per rotation")
    for (_, alpha), d in sorted(small.items()):
        for c, mk in [("accreted", "^"), ("eroded", "v")]:
            m, s = mean_se(d[c])
            ax.errorbar([BOND_10UM * (1 + 0.15 * (alpha - 3) / 2)], [max(m, FLOOR)], yerr=[s], color="k", marker=mk,
                        mfc="k" if c == "accreted" else "white", capsize=3, ls="none")
    ax.plot([], [], "k^", label="10 um (paper-table1-small, 1 rotation): N_g+ per rotation")
    ax.plot([], [], "kv", mfc="white", label="10 um: N_g- per rotation")
    if table1_dir:
        runs = table1_runs(table1_dir)
        for alpha, (rot, acc, ero) in runs.items():
            x = BOND_10UM * 1.6 * (1 + 0.15 * (alpha - 3) / 2)
            ax.plot([x], [max(acc, FLOOR)], "D", color="0.3")
            ax.plot([x], [max(ero, FLOOR)], "D", color="0.3", mfc="white")
        reached = ", ".join(f"{r:.1f}" for r, _, _ in runs.values())
        ax.plot([], [], "D", color="0.3", label=f"10 um, 5000 (paper-table1, one run an alpha, at {reached} rotations): N_g+")
        ax.plot([], [], "D", color="0.3", mfc="white", label="10 um, 5000: N_g- per rotation")
    if scale_csv:
        sc = rates(finals(scale_csv), "bed.d_min")
        sstyles = {1.0: ("tab:green", "^"), 5.0: ("tab:purple", "v")}
        for alpha in (1.0, 5.0):
            keys = sorted((k for k in sc if k[1] == alpha), reverse=True)
            sizes = ", ".join(f"{k[0] * 1e3:g}" for k in keys)
            lines(ax, sc, keys, [BOND_MM * (1e-3 / k[0]) ** 2 for k in keys], sstyles[alpha],
                  f"Table 1 at d_min {sizes} mm, alpha {alpha:g}: {{}}")
    ax.axvline(BOND_MM, color="0.6", lw=1)
    ax.axvline(BOND_10UM, color="0.6", lw=1)
    ax.text(BOND_MM * 1.05, ax.get_ylim()[1] * 0.5 if ax.get_yscale() == "linear" else 1, "paper-mm", rotation=90, color="0.4")
    ax.text(BOND_10UM * 0.7, 1, "paper-table1", rotation=90, color="0.4")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("bond number kappa R / (m g) of two d_min spheres")
    ax.set_ylabel("particles a rotation (crossings of the granule's border)")
    ax.set_title("Accretion and erosion against the bond number (mean +- 1 standard error;\n"
                 "counts over the horizon / rotations; 0 drawn at 0.3)", fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2)
    fig.tight_layout()
    fig.savefig(out_png, dpi=120)


if __name__ == "__main__":
    main(*[a if a != "-" else None for a in sys.argv[1:6]])
