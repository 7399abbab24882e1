#!/usr/bin/env python3
"""Inputs for running LIGGGHTS and LAMMPS on granudrum's benchmark drum (bench/compare/compare.sh).

  peer_inputs.py stl DIAMETER_M LENGTH_M NFACETS OUT.stl
      The drum as an ASCII STL in metres: NFACETS flat side facets (vertices on the circle of
      radius DIAMETER/2, as granudrum's make_drum_mesh), each split in two triangles, and two
      end caps as triangle fans, axis z, centred on z = 0 (the peers' convention; granudrum's
      drum runs from z = 0 to L). 4 x NFACETS triangles.

  peer_inputs.py bed2data BED OUT.data [--wet N_GRANULE N_WET --seed S]
      A granudrum bed file (granudrum-bed 1) as a LAMMPS data file (atom_style granular /
      sphere: id type diameter density x y z), shifted by -L/2 along z. Type 2 marks the wet set:
      the N_GRANULE particles nearest the bed's centre of mass and N_WET - N_GRANULE others drawn
      at random; granudrum bench --peer-bed wets exactly these, so every code wets the same ones.

  peer_inputs.py cgs IN_SI.data OUT_CGS.data
      The same data file in CGS units (cm, g/cm^3), for LIGGGHTS's wet model (see
      docs/benchmarks.md: in SI it ignores the bridges between the smallest particles).
"""
import math
import random
import sys


def write_stl(diameter, length, n, out):
    r = 0.5 * diameter
    z0, z1 = -0.5 * length, 0.5 * length

    def rim(k, z):
        a = 2.0 * math.pi * (k % n) / n
        return (r * math.cos(a), r * math.sin(a), z)

    tris = []
    for k in range(n):  # side: facet k spans the angles 2 pi k/n .. 2 pi (k+1)/n
        a, b = rim(k, z0), rim(k + 1, z0)
        c, d = rim(k + 1, z1), rim(k, z1)
        tris += [(a, b, c), (a, c, d)]
    for z in (z0, z1):  # caps: fans from the axis
        for k in range(n):
            tris.append(((0.0, 0.0, z), rim(k, z), rim(k + 1, z)))

    def normal(t):
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = t
        u = (bx - ax, by - ay, bz - az)
        v = (cx - ax, cy - ay, cz - az)
        m = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        s = math.sqrt(sum(c * c for c in m)) or 1.0
        return tuple(c / s for c in m)

    with open(out, "w") as f:
        f.write("solid granudrum_drum\n")
        for t in tris:
            f.write(" facet normal %.7e %.7e %.7e\n  outer loop\n" % normal(t))
            for p in t:
                f.write("   vertex %.10e %.10e %.10e\n" % p)
            f.write("  endloop\n endfacet\n")
        f.write("endsolid granudrum_drum\n")
    return len(tris)


def read_bed(path):
    head, rows = {}, []
    with open(path) as f:
        lines = f.read().split("\n")
    if not lines or not lines[0].startswith("granudrum-bed"):
        sys.exit("%s: not a granudrum bed file" % path)
    n = None
    for line in lines[1:]:
        if not line or line.startswith("#"):
            continue
        w = line.split()
        if n is None:
            head[w[0]] = w[1]
            if w[0] == "particles":
                n = int(w[1])
            continue
        if w[0] == "checksum":
            break
        rows.append([int(w[0])] + [float(x) for x in w[1:6]])
    if n is None or len(rows) != n:
        sys.exit("%s: truncated bed (%s of %s particles)" % (path, len(rows), n))
    return head, rows


def bed2data(bed, out, n_granule, n_wet, seed):
    head, rows = read_bed(bed)
    length = float(head["drum_length_m"])
    radius_drum = 0.5 * float(head["drum_diameter_m"])
    rows.sort(key=lambda r: r[0])  # by id
    mass = [r[2] for r in rows]
    com = [sum(m * r[3 + k] for m, r in zip(mass, rows)) / sum(mass) for k in range(3)]
    order = sorted(range(len(rows)), key=lambda i: sum((rows[i][3 + k] - com[k]) ** 2 for k in range(3)))
    wet = set(order[:n_granule])
    rest = sorted(order[n_granule:])
    rng = random.Random(seed)
    wet.update(rng.sample(rest, n_wet - n_granule))
    half = 0.5 * length
    b = 1.05 * max(radius_drum, half)
    with open(out, "w") as f:
        f.write("granudrum bed %s (z shifted by -L/2), type 2 = the %d wet particles\n\n" % (bed, len(wet)))
        f.write("%d atoms\n2 atom types\n\n" % len(rows))
        f.write("%.6e %.6e xlo xhi\n%.6e %.6e ylo yhi\n%.6e %.6e zlo zhi\n\nAtoms\n\n" % (-b, b, -b, b, -b, b))
        for k, (pid, rad, m, x, y, z) in enumerate(rows):
            d = 2.0 * rad
            rho = m / (math.pi / 6.0 * d ** 3)
            f.write("%d %d %.9e %.9g %.12e %.12e %.12e\n" % (k + 1, 2 if k in wet else 1, d, rho, x, y, z - half))
    return len(rows), len(wet)


def to_cgs(src, out):
    with open(src) as f:
        lines = f.read().split("\n")
    res, in_atoms = [], False
    for line in lines:
        w = line.split()
        if len(w) == 4 and w[2].endswith("lo") and w[3].endswith("hi"):
            res.append("%.6e %.6e %s %s" % (float(w[0]) * 100, float(w[1]) * 100, w[2], w[3]))
            continue
        if w and w[0][0].isalpha():
            in_atoms = w[0] == "Atoms"
        if in_atoms and len(w) >= 7 and not w[0][0].isalpha():
            d, rho = float(w[2]) * 100, float(w[3]) * 1e-3
            x, y, z = (float(v) * 100 for v in w[4:7])
            res.append("%s %s %.9e %.9g %.12e %.12e %.12e" % (w[0], w[1], d, rho, x, y, z))
            continue
        res.append(line)
    with open(out, "w") as f:
        f.write("\n".join(res))


def main(argv):
    if len(argv) < 2:
        sys.exit(__doc__)
    cmd = argv[1]
    if cmd == "stl" and len(argv) == 6:
        n = write_stl(float(argv[2]), float(argv[3]), int(argv[4]), argv[5])
        print("%d triangles -> %s" % (n, argv[5]))
    elif cmd == "bed2data" and len(argv) >= 4:
        n_granule, n_wet, seed = 100, 300, 1
        rest = argv[4:]
        if "--wet" in rest:
            i = rest.index("--wet")
            n_granule, n_wet = int(rest[i + 1]), int(rest[i + 2])
        if "--seed" in rest:
            seed = int(rest[rest.index("--seed") + 1])
        n, w = bed2data(argv[2], argv[3], n_granule, n_wet, seed)
        print("%d particles (%d wet) -> %s" % (n, w, argv[3]))
    elif cmd == "cgs" and len(argv) == 4:
        to_cgs(argv[2], argv[3])
        print("CGS -> %s" % argv[3])
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main(sys.argv)
