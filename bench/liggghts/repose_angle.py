#!/usr/bin/env python3
"""Convert a LIGGGHTS heap dump to final_positions.txt and estimate a rough repose angle.

Input: a LIGGGHTS `dump custom ... id x y z radius` snapshot (one frame).
Output file: header line `x y z radius`, then one particle per line, SI metres.

Rough angle (python stdlib only; the project re-reads the files with its own operators):
following the dissertation's radial profiling, the plate is cut into `sectors` equal
azimuthal sectors and radial rings of width `bin` (default one particle diameter) around
the heap axis (the horizontal centroid of the particles). In each (sector, ring) cell the
highest particle top z + radius is taken; the envelope h(rho) is the mean of these
maxima over the sectors (the ring maximum near the axis, where cells are narrower
than a particle).
  * h      = maximum of the envelope (heap height above the plate);
  * r_base = mean over sectors of the outer radius of the outermost ring whose top is
             still above `layers` particle diameters (default 1.5: more than a monolayer);
  * angle_hr  = atan(h / r_base)        (tan theta = h / r, the dissertation's relation);
  * angle_fit = atan(-slope) of a least-squares line through the envelope points with
                0.2 h < h(rho) < 0.8 h (the flank between apex and foot).
"""
import argparse
import math
import sys


def read_dump(path):
    """Return list of (x, y, z, radius) from a LIGGGHTS/LAMMPS custom dump."""
    with open(path) as f:
        lines = f.read().splitlines()
    try:
        i = next(k for k, s in enumerate(lines) if s.startswith("ITEM: ATOMS"))
    except StopIteration:
        raise SystemExit("%s: no 'ITEM: ATOMS' section" % path)
    cols = lines[i].split()[2:]
    for c in ("x", "y", "z", "radius"):
        if c not in cols:
            raise SystemExit("%s: dump lacks column '%s' (has %s)" % (path, c, cols))
    ix, iy, iz, ir = (cols.index(c) for c in ("x", "y", "z", "radius"))
    out = []
    for s in lines[i + 1:]:
        if s.startswith("ITEM:"):
            break  # only the first frame
        f = s.split()
        if f:
            out.append((float(f[ix]), float(f[iy]), float(f[iz]), float(f[ir])))
    return out


def read_positions(path):
    """Return list of (x, y, z, radius) from a final_positions.txt file."""
    out = []
    with open(path) as f:
        header = f.readline().split()
        if header != ["x", "y", "z", "radius"]:
            raise SystemExit("%s: header must be 'x y z radius', got %s" % (path, header))
        for s in f:
            p = s.split()
            if p:
                out.append(tuple(float(v) for v in p))
    return out


def write_positions(path, parts):
    with open(path, "w") as f:
        f.write("x y z radius\n")
        for p in parts:
            f.write("%.9e %.9e %.9e %.9e\n" % p)


def rough_angle(parts, sectors=20, bin_width=None, layers=1.5):
    if not parts:
        raise SystemExit("no particles")
    n = len(parts)
    cx = sum(p[0] for p in parts) / n
    cy = sum(p[1] for p in parts) / n
    dmean = 2.0 * sum(p[3] for p in parts) / n
    w = bin_width if bin_width else dmean
    top = {}  # (sector, ring) -> max top z
    for x, y, z, r in parts:
        dx, dy = x - cx, y - cy
        ring = int(math.hypot(dx, dy) / w)
        sec = int((math.atan2(dy, dx) + math.pi) / (2.0 * math.pi) * sectors) % sectors
        key = (sec, ring)
        top[key] = max(top.get(key, 0.0), z + r)
    nring = 1 + max(k[1] for k in top)
    env = []
    for j in range(nring):
        cells = [top.get((s, j), 0.0) for s in range(sectors)]
        if 2.0 * math.pi * (j + 0.5) * w / sectors < w:
            # Near the axis a sector cell is narrower than a particle, so many cells are
            # empty by geometry, not because the heap is low: use the ring maximum.
            env.append(max(cells))
        else:
            env.append(sum(cells) / sectors)
    h = max(env)
    thresh = layers * dmean
    radii = []
    for s in range(sectors):
        # Outer radius of the outermost ring of this sector still above the threshold.
        js = [j for j in range(nring) if top.get((s, j), 0.0) > thresh]
        radii.append((max(js) + 1) * w if js else 0.0)
    r_base = sum(radii) / sectors
    pts = [((j + 0.5) * w, env[j]) for j in range(nring) if 0.2 * h < env[j] < 0.8 * h]
    angle_fit = float("nan")
    if len(pts) >= 2:
        mx = sum(p[0] for p in pts) / len(pts)
        my = sum(p[1] for p in pts) / len(pts)
        sxx = sum((p[0] - mx) ** 2 for p in pts)
        sxy = sum((p[0] - mx) * (p[1] - my) for p in pts)
        if sxx > 0.0:
            angle_fit = math.degrees(math.atan(-sxy / sxx))
    angle_hr = math.degrees(math.atan(h / r_base)) if r_base > 0.0 else float("nan")
    return {"n": n, "center_x_m": cx, "center_y_m": cy, "h_m": h, "r_base_m": r_base,
            "angle_hr_deg": angle_hr, "angle_fit_deg": angle_fit, "fit_points": len(pts),
            "envelope_m": [round(v, 6) for v in env]}


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("input", help="LIGGGHTS dump (or final_positions.txt with --positions)")
    p.add_argument("--out", help="write final_positions.txt here")
    p.add_argument("--positions", action="store_true", help="input is already x y z radius")
    p.add_argument("--sectors", type=int, default=20)
    p.add_argument("--bin", type=float, default=0.0, help="ring width [m] (0: one diameter)")
    p.add_argument("--layers", type=float, default=1.5,
                   help="base edge: top below this many diameters")
    a = p.parse_args(argv)
    if a.sectors < 1:
        p.error("--sectors must be >= 1")
    if a.bin < 0.0:
        p.error("--bin must be >= 0 m")
    parts = read_positions(a.input) if a.positions else read_dump(a.input)
    if a.out:
        write_positions(a.out, parts)
    res = rough_angle(parts, a.sectors, a.bin if a.bin > 0.0 else None, a.layers)
    print("particles %d  h_m %.5f  r_base_m %.5f  angle_hr_deg %.2f  angle_fit_deg %.2f (%d pts)"
          % (res["n"], res["h_m"], res["r_base_m"], res["angle_hr_deg"], res["angle_fit_deg"],
             res["fit_points"]))
    print("envelope_m (ring width %s m): %s" % (a.bin or "d", res["envelope_m"]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
