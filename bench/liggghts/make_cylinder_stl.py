#!/usr/bin/env python3
"""Write an ASCII STL of an open cylinder shell (side wall only, no lids) for LIGGGHTS.

The cylinder axis is z, the bottom edge sits at z = 0. Coordinates are in metres.
The side is cut into `segments` facets around the circumference and `rows` rings
along the height so that no triangle has an extreme aspect ratio (LIGGGHTS' mesh
contact search is happier with near-equilateral elements).

The polygon vertices lie on a circle of radius R / cos(pi / segments): then the
flat facets are tangent to the nominal inner radius R at their mid-lines, so the
inner clearance is never smaller than R (the facet corners are at most
R (1/cos(pi/segments) - 1) further out; 0.1 % of R for 72 segments).

Usage: make_cylinder_stl.py OUT.stl [--radius 0.01] [--height 0.03]
                           [--segments 72] [--rows 0 (auto)]
"""
import argparse
import math
import sys


def cylinder_triangles(radius, height, segments, rows):
    """Return a list of triangles ((x,y,z) * 3) for the open cylinder side wall."""
    rv = radius / math.cos(math.pi / segments)
    ring = [(rv * math.cos(2.0 * math.pi * k / segments),
             rv * math.sin(2.0 * math.pi * k / segments)) for k in range(segments)]
    tris = []
    for j in range(rows):
        z0 = height * j / rows
        z1 = height * (j + 1) / rows
        for k in range(segments):
            (xa, ya), (xb, yb) = ring[k], ring[(k + 1) % segments]
            a0, b0 = (xa, ya, z0), (xb, yb, z0)
            a1, b1 = (xa, ya, z1), (xb, yb, z1)
            # Counter-clockwise seen from outside: normal points away from the axis.
            tris.append((a0, b0, b1))
            tris.append((a0, b1, a1))
    return tris


def normal(t):
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = t
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = cx - ax, cy - ay, cz - az
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    n = math.sqrt(nx * nx + ny * ny + nz * nz)
    return nx / n, ny / n, nz / n


def write_stl(path, tris, name="cylinder"):
    with open(path, "w") as f:
        f.write("solid %s\n" % name)
        for t in tris:
            f.write("  facet normal %.9e %.9e %.9e\n    outer loop\n" % normal(t))
            for v in t:
                f.write("      vertex %.9e %.9e %.9e\n" % v)
            f.write("    endloop\n  endfacet\n")
        f.write("endsolid %s\n" % name)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out")
    p.add_argument("--radius", type=float, default=0.010, help="inner radius [m]")
    p.add_argument("--height", type=float, default=0.030, help="height [m]")
    p.add_argument("--segments", type=int, default=72, help="facets around the circumference")
    p.add_argument("--rows", type=int, default=0,
                   help="rings along the height (0: facets about 3x as tall as wide)")
    a = p.parse_args(argv)
    if not (a.radius > 0.0):
        p.error("--radius must be > 0 m")
    if not (a.height > 0.0):
        p.error("--height must be > 0 m")
    if a.segments < 8:
        p.error("--segments must be >= 8")
    if a.rows < 0:
        p.error("--rows must be >= 0")
    rows = a.rows
    if rows == 0:
        width = 2.0 * math.pi * a.radius / a.segments
        rows = max(1, int(round(a.height / (3.0 * width))))
    tris = cylinder_triangles(a.radius, a.height, a.segments, rows)
    write_stl(a.out, tris)
    print("wrote %s: %d triangles (%d segments x %d rows), R = %g m, H = %g m"
          % (a.out, len(tris), a.segments, rows, a.radius, a.height))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
