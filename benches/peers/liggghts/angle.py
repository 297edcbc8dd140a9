"""The dynamic angle of repose of a drum's bed from particle positions (run.sh --hertz).

Each file is one frame: wetdem's state CSV (header id,x,y,z,...) or a LIGGGHTS custom dump
(ITEM: ATOMS id x y z). The angle of a frame is that of the bed's principal axis in the
x-z plane (the drum's axis is y, gravity -z): a bed filling a segment of the drum is
longest along its free surface, so the axis of its cross-section's largest second moment
lies along the surface, whatever its curvature at the ends. Prints the mean and the
standard deviation over the frames, in degrees from the horizontal.

Usage: python3 angle.py FRAME...
"""
import math
import sys


def positions(path):
    xs, zs = [], []
    with open(path) as f:
        lines = f.read().splitlines()
    if lines[0].startswith("id,"):
        cols = lines[0].split(",")
        ix, iz = cols.index("x"), cols.index("z")
        rows = (l.split(",") for l in lines[1:] if l)
    else:
        at = next(k for k, l in enumerate(lines) if l.startswith("ITEM: ATOMS"))
        cols = lines[at].split()[2:]
        ix, iz = cols.index("x"), cols.index("z")
        rows = (l.split() for l in lines[at + 1:] if l)
    for r in rows:
        xs.append(float(r[ix]))
        zs.append(float(r[iz]))
    return xs, zs


def angle(xs, zs):
    n = len(xs)
    mx, mz = sum(xs) / n, sum(zs) / n
    sxx = sum((x - mx) ** 2 for x in xs) / n
    szz = sum((z - mz) ** 2 for z in zs) / n
    sxz = sum((x - mx) * (z - mz) for x, z in zip(xs, zs)) / n
    a = 0.5 * math.atan2(2 * sxz, sxx - szz)
    return abs(math.degrees(a))


def main():
    angles = [angle(*positions(p)) for p in sys.argv[1:]]
    m = sum(angles) / len(angles)
    sd = math.sqrt(sum((a - m) ** 2 for a in angles) / max(len(angles) - 1, 1))
    print(f"{m:.2f} {sd:.2f} {len(angles)}")


if __name__ == "__main__":
    main()
