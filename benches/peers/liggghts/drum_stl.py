#!/usr/bin/env python3
"""Write a closed faceted drum (docs/model.md 8) as an ASCII STL: `facets` planar facets whose
edges lie on the circle of diameter D about the y axis (the first edge at angle 0 from +x,
angles towards -z), and two end caps at y = +-L/2 as fans of triangles.
Usage: drum_stl.py D L facets > drum.stl"""
import math
import sys

d, length, n = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
r, h = d / 2, length / 2
pts = [(r * math.cos(2 * math.pi * k / n), -r * math.sin(2 * math.pi * k / n)) for k in range(n)]


def tri(a, b, c):
    ux, uy, uz = (b[i] - a[i] for i in range(3))
    vx, vy, vz = (c[i] - a[i] for i in range(3))
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    m = math.sqrt(nx * nx + ny * ny + nz * nz) or 1.0
    print(f"facet normal {nx/m:e} {ny/m:e} {nz/m:e}\n outer loop")
    for p in (a, b, c):
        print(f"  vertex {p[0]:.9e} {p[1]:.9e} {p[2]:.9e}")
    print(" endloop\nendfacet")


print("solid drum")
for k in range(n):
    (x0, z0), (x1, z1) = pts[k], pts[(k + 1) % n]
    a, b, c, e = (x0, -h, z0), (x1, -h, z1), (x1, h, z1), (x0, h, z0)
    tri(a, b, c)
    tri(a, c, e)
    tri((0, h, 0), (x0, h, z0), (x1, h, z1))
    tri((0, -h, 0), (x1, -h, z1), (x0, -h, z0))
print("endsolid drum")
