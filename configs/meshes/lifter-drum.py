#!/usr/bin/env python3
"""Write the STL of a drum with lifter bars (docs/scene.md, drum.mesh).

    configs/meshes/lifter-drum.py [--diameter 0.04] [--length 0.024] [--lifters 4]
        [--height 0.004] [--width 0.003] [--facets 48] [--rings 1] OUT.stl

A drum of `facets` flat facets on the circle of `diameter` (m), `length` long along y
(centred on the origin), with `lifters` bars (`width` wide at the mantle, `height` high, of trapezoidal
section: the inner face spans 0.7 of the foot's angle) along its whole length, the first centred at angle 0
(from +x towards -z, as wetdem measures the drum's angle); `--height 0` gives the plain
drum. The cross-section is star-shaped about the axis, so each end cap is a fan from its
centre. ASCII STL in metres; every shared corner is written with the same digits, so that
wetdem welds the triangles into one closed surface.
"""
import argparse
import math


def section(r, facets, lifters, height, width):
    """Corners of the cross-section (u, v) = (x, -z), in order of increasing angle: the
    facets' corners outside the bars' footprints, and each bar's four corners (where its
    sides meet the circle, and its inner face)."""
    hw = 0.5 * width
    foot = math.asin(hw / r) if lifters and height > 0 else 0.0
    centres = [2 * math.pi * i / lifters for i in range(lifters)] if foot else []
    rel = lambda a, c: (a - c + math.pi) % (2 * math.pi) - math.pi  # in (-pi, pi]
    items = []  # (angle where it starts, its corners in order)
    for k in range(facets):
        a = 2 * math.pi * k / facets
        # a facet corner on or within a footprint is replaced by the bar's corners
        if all(abs(rel(a, c)) > foot + 1e-9 for c in centres):
            items.append((a, [(r * math.cos(a), r * math.sin(a))]))
    for c in centres:
        d, e = (math.cos(c), math.sin(c)), (-math.sin(c), math.cos(c))
        # The inner face spans 0.7 of the footprint's angle, so that the angle grows along
        # the whole boundary (a bar with parallel sides would fold the end caps' fans).
        t_rim, t_in = math.sqrt(r * r - hw * hw), r - height
        s_in = t_in * math.tan(0.7 * foot)
        corners = [(t * d[0] + s * e[0], t * d[1] + s * e[1]) for s, t in [(-hw, t_rim), (-s_in, t_in), (s_in, t_in), (hw, t_rim)]]
        items.append(((c - foot) % (2 * math.pi), corners))
    items.sort(key=lambda i: i[0])
    return [p for _, cs in items for p in cs]


def triangles(sec, length, rings=1):
    h = 0.5 * length
    rim = lambda k, y: (sec[k % len(sec)][0], y, -sec[k % len(sec)][1])
    ys = [h - length * j / rings for j in range(rings)] + [-h]
    out = []
    n = len(sec)
    for k in range(n):
        for y0, y1 in zip(ys, ys[1:]):
            p0, p1, q0, q1 = rim(k, y0), rim(k + 1, y0), rim(k, y1), rim(k + 1, y1)
            out += [(p0, q0, q1), (p0, q1, p1)]
    for y, flip in ((h, False), (-h, True)):
        c = (0.0, y, 0.0)
        for k in range(n):
            a, b = rim(k, y), rim(k + 1, y)
            out.append((c, b, a) if flip else (c, a, b))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--diameter", type=float, default=0.04)
    ap.add_argument("--length", type=float, default=0.024)
    ap.add_argument("--lifters", type=int, default=4)
    ap.add_argument("--height", type=float, default=0.004)
    ap.add_argument("--width", type=float, default=0.003)
    ap.add_argument("--facets", type=int, default=48)
    ap.add_argument("--rings", type=int, default=1, help="the mantle cut into this many rings along y (a finer mesh)")
    ap.add_argument("out")
    a = ap.parse_args()
    if a.height >= 0.5 * a.diameter or a.width >= a.diameter or a.height < 0:
        ap.error("the lifters must fit the drum: 0 <= height < diameter / 2, width < diameter")
    tris = triangles(section(0.5 * a.diameter, a.facets, a.lifters, a.height, a.width), a.length, a.rings)
    f = lambda x: f"{x:.12e}"
    with open(a.out + ".tmp", "w") as o:
        o.write(f"solid lifter-drum\n")
        for t in tris:
            o.write("facet normal 0 0 0\n  outer loop\n")
            for v in t:
                o.write(f"    vertex {f(v[0])} {f(v[1])} {f(v[2])}\n")
            o.write("  endloop\nendfacet\n")
        o.write("endsolid lifter-drum\n")
    import os
    os.replace(a.out + ".tmp", a.out)
    print(f"{a.out}: {len(tris)} triangles, {a.lifters if a.height > 0 else 0} lifters {a.height * 1e3:g} mm high")


if __name__ == "__main__":
    main()
