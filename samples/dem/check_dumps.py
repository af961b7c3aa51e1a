#!/usr/bin/env python3
"""Consistency checks of a samples/dem run (plain Python 3, no packages).

    check_dumps.py OUT_DIR [--theta-col v_theta]

Per snapshot of OUT_DIR/atoms.dump[.gz] and contacts.dump[.gz] (LAMMPS names; the LIGGGHTS
twin is read through the same column aliases):
  * virial: P_atoms = -sum(sxx+syy)/2 / area against virial.txt (relative difference);
  * contacts: P_contacts = sum(fn dist)/(2 area) and the full tensor sum(r_i f_j) against the
    per-atom stress (checks the sign and frame of the tangential force);
  * Z: mean contacts of grains with >= 2 contacts (fn > 0, dist < Ra+Rb), rattlers;
  * theta: theta(k) - theta(k-1) against mean omega x N_step x dt (when f_wmean is dumped).
Prints one line per snapshot and a summary; exit 1 when a check fails its tolerance.
"""
import gzip
import math
import os
import sys


def opener(path):
    return gzip.open(path, "rt") if path.endswith(".gz") else open(path)


def find(out, stem):
    for ext in ("dump", "dump.gz"):
        p = os.path.join(out, stem + "." + ext)
        if os.path.exists(p):
            return p
    raise SystemExit("no %s.dump[.gz] in %s" % (stem, out))


def snapshots(path):
    """Yields (timestep, box [(lo,hi)]*3, columns, rows) of a LAMMPS text dump."""
    with opener(path) as f:
        line = f.readline()
        while line:
            if not line.startswith("ITEM: TIMESTEP"):
                raise SystemExit("%s: expected ITEM: TIMESTEP, got %r" % (path, line))
            step = int(f.readline())
            f.readline()  # ITEM: NUMBER OF ...
            n = int(f.readline())
            f.readline()  # ITEM: BOX BOUNDS
            box = [tuple(float(v) for v in f.readline().split()[:2]) for _ in range(3)]
            cols = f.readline().split()[2:]
            rows = [f.readline().split() for _ in range(n)]
            yield step, box, cols, rows
            line = f.readline()


ALIASES = {  # key: candidate column names, LAMMPS first, then the LIGGGHTS twin
    "theta": ["v_theta", "d_theta", "f_theta"],
    "sxx": ["c_sa[1]"], "syy": ["c_sa[2]"], "sxy": ["c_sa[4]"],
    "wmean": ["f_wmean"],
    "a": ["c_pl[1]", "c_cl[1]"], "b": ["c_pl[2]", "c_cl[2]"],
    "dist": ["c_pf[1]"], "fn": ["c_pf[2]"], "ftx": ["c_pf[3]"], "fty": ["c_pf[4]"],
    "dx": ["c_pf[6]"], "dy": ["c_pf[7]"],
}


def col(cols, key):
    for name in ALIASES[key]:
        if name in cols:
            return cols.index(name)
    return None


def main():
    out = sys.argv[1]
    nstep_dt = None
    atoms_p, contacts_p = find(out, "atoms"), find(out, "contacts")
    vir = {}
    with open(os.path.join(out, "virial.txt")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            t, p, a = line.split()[:3]
            vir[int(t)] = (float(p), float(a))
    worst_vir = worst_ct = worst_th = 0.0
    zs = []
    prev_theta = None
    prev_step = None
    for (st, box, ac, ar), (st2, box2, cc, cr) in zip(snapshots(atoms_p), snapshots(contacts_p)):
        assert st == st2, (st, st2)
        lx, ly = box[0][1] - box[0][0], box[1][1] - box[1][0]
        area = lx * ly
        i_id, i_r = ac.index("id"), ac.index("radius")
        sxx, syy, sxy = (col(ac, k) for k in ("sxx", "syy", "sxy"))
        s_xx = sum(float(r[sxx]) for r in ar)
        s_yy = sum(float(r[syy]) for r in ar)
        s_xy = sum(float(r[sxy]) for r in ar)
        p_atoms = -(s_xx + s_yy) / 2.0 / area
        line = "step %d  P_atoms %.12g" % (st, p_atoms)
        if st in vir:
            pv, av = vir[st]
            rel = abs(p_atoms - pv) / max(abs(pv), 1e-300)
            worst_vir = max(worst_vir, rel)
            line += "  P_virial %.12g  rel %.2e  area rel %.1e" % (pv, rel, abs(av - area) / area)
        radius = {int(float(r[i_id])): float(r[i_r]) for r in ar}
        ia, ib, idist, ifn = (col(cc, k) for k in ("a", "b", "dist", "fn"))
        iftx, ifty, idx, idy = (col(cc, k) for k in ("ftx", "fty", "dx", "dy"))
        nc = {}
        wxx = wyy = wxy = wyx = 0.0
        wn = 0.0
        for r in cr:
            a, b = int(float(r[ia])), int(float(r[ib]))
            fn, dist = float(r[ifn]), float(r[idist])
            wn += fn * dist
            if idx is not None:
                dx, dy = float(r[idx]), float(r[idy])
                fx = fn * dx / dist + float(r[iftx])
                fy = fn * dy / dist + float(r[ifty])
                wxx += dx * fx
                wyy += dy * fy
                wxy += dx * fy
                wyx += dy * fx
            if fn > 0 and dist < radius[a] + radius[b]:
                nc[a] = nc.get(a, 0) + 1
                nc[b] = nc.get(b, 0) + 1
        p_ct = wn / (2.0 * area)
        rel_ct = abs(p_ct - p_atoms) / max(abs(p_atoms), 1e-300)
        line += "  P_contacts rel %.2e" % rel_ct
        if idx is not None:
            # stress/atom holds -(r (x) f) summed over atoms: sum = -W
            e = max(abs(wxx + s_xx), abs(wyy + s_yy), abs(min(wxy, wyx, key=lambda w: abs(w + s_xy)) + s_xy))
            rel_t = e / max(abs(s_xx) + abs(s_yy), 1e-300)
            line += "  tensor rel %.2e" % rel_t
            rel_ct = max(rel_ct, rel_t)
        worst_ct = max(worst_ct, rel_ct)
        bearing = [c for c in nc.values() if c >= 2]
        z = sum(bearing) / len(bearing) if bearing else float("nan")
        zs.append(z)
        line += "  Z %.3f  rattlers %d" % (z, len(ar) - len(bearing))
        ith, iw = col(ac, "theta"), col(ac, "wmean")
        if ith is not None:
            theta = {int(float(r[i_id])): float(r[ith]) for r in ar}
            if prev_theta is not None and iw is not None:
                if nstep_dt is None:
                    nstep_dt = (st - prev_step) * float(os.environ.get("DT", "4e-5"))
                err = 0.0
                scale = 1e-300
                for r in ar:
                    k = int(float(r[i_id]))
                    d = theta[k] - prev_theta[k]
                    err = max(err, abs(d - float(r[iw]) * nstep_dt))
                    scale = max(scale, abs(d))
                worst_th = max(worst_th, err / scale)
                line += "  dtheta rel %.1e (max |dtheta| %.3g rad)" % (err / scale, scale)
            prev_theta, prev_step = theta, st
        print(line)
    zz = [z for z in zs if z == z]
    print("snapshots %d  worst virial rel %.2e  worst contact rel %.2e  worst dtheta rel %.1e  "
          "Z mean %.3f min %.3f max %.3f" % (len(zs), worst_vir, worst_ct, worst_th,
                                             sum(zz) / len(zz), min(zz), max(zz)))
    # The contact forces are re-evaluated at the dump with the end-of-step velocities (the
    # damping part differs from the force the step used by O(velocity)): 1e-4, not 1e-6.
    ok = worst_vir < 1e-6 and worst_ct < 1e-4 and worst_th < 1e-9
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
