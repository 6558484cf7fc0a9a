"""numba kernels: cell sort, Verlet half list with history transfer, RSA placement.

No Python objects inside; see :mod:`screenfem.dem._kernels` for the state layout.
"""

import math

import numpy as np
from numba import njit

from screenfem.dem._kernels_contact import (
    STATUS_GRID_TOO_SMALL,
    STATUS_NEIGHBOR_OVERFLOW,
    STATUS_OK,
    STATUS_WALL_OVERFLOW,
    WALL_CIRCLE,
    WALL_NONE,
    WALL_POLYGON,
)


@njit(cache=True)
def _permute_rows(a, order, tmp):
    n = order.shape[0]
    for c in range(a.shape[1]):
        for i in range(n):
            tmp[i] = a[order[i], c]
        for i in range(n):
            a[i, c] = tmp[i]


@njit(cache=True)
def _permute(a, order, tmp):
    n = order.shape[0]
    for i in range(n):
        tmp[i] = a[order[i]]
    for i in range(n):
        a[i] = tmp[i]


@njit(cache=True)
def rebuild(pos, vel, omg, rad, mass, inertia, frc, trq, f_ext, t_ext, ids, w_xi, x_ref,
            nb_start, nb_j, nb_xi, old_start, old_j, old_xi,
            grid, cell_rank, cell_start, order, itmp, ftmp,
            wall_kind, wall_geom, wc_idx, wc_start, wc_seg, segs, seg_cell_start, seg_cell,
            skin):
    """Sort particles by cell, rebuild the Verlet half list and wall candidates.

    Tangential histories are carried over from the old list, so a contact
    keeps its spring across rebuilds.  ``grid`` = (x0, y0, h, ncx, ncy);
    ``cell_rank[cy * ncx + cx]`` is the position of a cell along a Z-order
    (Morton) curve, so that disks near in space are near in memory.
    Returns (status, n_pairs_needed, n_wall_candidates, wall_entries_needed).
    """
    n = pos.shape[0]
    x0 = grid[0]
    y0 = grid[1]
    h = grid[2]
    ncx = int(grid[3])
    ncy = int(grid[4])
    rmax = 0.0
    for i in range(n):
        rmax = max(rmax, rad[i])
    if 2.0 * rmax + skin > h:
        return STATUS_GRID_TOO_SMALL, 0, 0, 0
    # counting sort by cell rank: spatial locality for the force loop
    ncell = ncx * ncy
    for c in range(ncell + 1):
        cell_start[c] = 0
    for i in range(n):
        cx = min(max(int((pos[i, 0] - x0) / h), 0), ncx - 1)
        cy = min(max(int((pos[i, 1] - y0) / h), 0), ncy - 1)
        itmp[i] = cell_rank[cy * ncx + cx]
        cell_start[itmp[i] + 1] += 1
    for c in range(ncell):
        cell_start[c + 1] += cell_start[c]
    # order[a] = old slot of the particle that goes to new slot a
    for i in range(n):
        c = itmp[i]
        order[cell_start[c]] = i
        cell_start[c] += 1
    for c in range(ncell, 0, -1):
        cell_start[c] = cell_start[c - 1]
    cell_start[0] = 0
    # save the old list before the particles move slots
    m_old = nb_start[n]
    for i in range(n + 1):
        old_start[i] = nb_start[i]
    for k in range(m_old):
        old_j[k] = nb_j[k]
        old_xi[k, 0] = nb_xi[k, 0]
        old_xi[k, 1] = nb_xi[k, 1]
    _permute_rows(pos, order, ftmp)
    _permute_rows(vel, order, ftmp)
    _permute_rows(frc, order, ftmp)
    _permute_rows(f_ext, order, ftmp)
    _permute_rows(w_xi, order, ftmp)
    _permute(omg, order, ftmp)
    _permute(rad, order, ftmp)
    _permute(mass, order, ftmp)
    _permute(inertia, order, ftmp)
    _permute(trq, order, ftmp)
    _permute(t_ext, order, ftmp)
    for a in range(n):
        itmp[a] = ids[order[a]]
    for a in range(n):
        ids[a] = itmp[a]
    for a in range(n):
        x_ref[a, 0] = pos[a, 0]
        x_ref[a, 1] = pos[a, 1]
    cap = nb_j.shape[0]
    status = STATUS_OK
    k = 0
    for a in range(n):
        nb_start[a] = min(k, cap)
        xa = pos[a, 0]
        ya = pos[a, 1]
        ra = rad[a]
        cx = min(max(int((xa - x0) / h), 0), ncx - 1)
        cy = min(max(int((ya - y0) / h), 0), ncy - 1)
        oa = order[a]
        for ey in range(max(cy - 1, 0), min(cy + 2, ncy)):
            for ex in range(max(cx - 1, 0), min(cx + 2, ncx)):
                c = cell_rank[ey * ncx + ex]
                for b in range(max(cell_start[c], a + 1), cell_start[c + 1]):
                    dx = xa - pos[b, 0]
                    dy = ya - pos[b, 1]
                    cut = ra + rad[b] + skin
                    if dx * dx + dy * dy < cut * cut:
                        if k < cap:
                            nb_j[k] = b
                            # history of (old oa, old ob) lives under the lower old slot
                            ob = order[b]
                            hx = 0.0
                            hy = 0.0
                            if oa < ob:
                                for q in range(old_start[oa], old_start[oa + 1]):
                                    if old_j[q] == ob:
                                        hx = old_xi[q, 0]
                                        hy = old_xi[q, 1]
                                        break
                            else:
                                for q in range(old_start[ob], old_start[ob + 1]):
                                    if old_j[q] == oa:
                                        hx = -old_xi[q, 0]
                                        hy = -old_xi[q, 1]
                                        break
                            nb_xi[k, 0] = hx
                            nb_xi[k, 1] = hy
                        else:
                            status = STATUS_NEIGHBOR_OVERFLOW
                        k += 1
    nb_start[n] = min(k, cap)
    if status != STATUS_OK:
        return status, k, 0, 0
    # wall candidates: every particle within skin of the wall
    if wall_kind == WALL_NONE:
        return status, k, 0, 0
    wcap = wc_seg.shape[0]
    nc = 0
    m = 0
    for a in range(n):
        ra = rad[a]
        keep = False
        if wall_kind == WALL_CIRCLE:
            dx = pos[a, 0] - wall_geom[0]
            dy = pos[a, 1] - wall_geom[1]
            keep = wall_geom[2] - math.sqrt(dx * dx + dy * dy) < ra + skin
            if keep:
                wc_idx[nc] = a
                wc_start[nc] = 0
                nc += 1
        else:
            cx = min(max(int((pos[a, 0] - x0) / h), 0), ncx - 1)
            cy = min(max(int((pos[a, 1] - y0) / h), 0), ncy - 1)
            lo = m
            cut = ra + skin
            for ey in range(max(cy - 1, 0), min(cy + 2, ncy)):
                for ex in range(max(cx - 1, 0), min(cx + 2, ncx)):
                    c = ey * ncx + ex
                    for q in range(seg_cell_start[c], seg_cell_start[c + 1]):
                        s = seg_cell[q]
                        dup = False
                        for p in range(lo, min(m, wcap)):
                            if wc_seg[p] == s:
                                dup = True
                                break
                        if dup:
                            continue
                        # distance to this one segment
                        ax = segs[s, 0]
                        ay = segs[s, 1]
                        sx = segs[s, 2] - ax
                        sy = segs[s, 3] - ay
                        ss = sx * sx + sy * sy
                        t = ((pos[a, 0] - ax) * sx + (pos[a, 1] - ay) * sy) / ss if ss > 0 else 0.0
                        t = min(max(t, 0.0), 1.0)
                        d2 = (pos[a, 0] - ax - t * sx) ** 2 + (pos[a, 1] - ay - t * sy) ** 2
                        if d2 < cut * cut:
                            if m < wcap:
                                wc_seg[m] = s
                            m += 1
            if m > lo:
                keep = True
                wc_idx[nc] = a
                wc_start[nc] = lo
                nc += 1
                wc_start[nc] = m
        if not keep:
            w_xi[a, 0] = 0.0
            w_xi[a, 1] = 0.0
    if m > wcap:
        return STATUS_WALL_OVERFLOW, k, nc, m
    return status, k, nc, m


@njit(cache=True)
def rsa_place(cand, rad, placed, n_placed, wall_kind, wall_geom, segs, grid, head, nxt):
    """Random sequential addition of disks ``rad[n_placed:]`` at candidate points.

    Candidates are tried in order; a disk is accepted if it lies inside the
    container and overlaps nobody.  Returns (n_placed, candidates used).
    """
    x0 = grid[0]
    y0 = grid[1]
    h = grid[2]
    ncx = int(grid[3])
    ncy = int(grid[4])
    n = rad.shape[0]
    used = 0
    for c in range(cand.shape[0]):
        if n_placed >= n:
            break
        used = c + 1
        px = cand[c, 0]
        py = cand[c, 1]
        r = rad[n_placed]
        if wall_kind == WALL_CIRCLE:
            if math.sqrt((px - wall_geom[0]) ** 2 + (py - wall_geom[1]) ** 2) > wall_geom[2] - r:
                continue
        elif wall_kind == WALL_POLYGON:
            inside = False
            dmin2 = np.inf
            for s in range(segs.shape[0]):
                ax = segs[s, 0]
                ay = segs[s, 1]
                bx = segs[s, 2]
                by = segs[s, 3]
                if (ay > py) != (by > py):
                    if px < ax + (py - ay) * (bx - ax) / (by - ay):
                        inside = not inside
                ex = bx - ax
                ey = by - ay
                ee = ex * ex + ey * ey
                t = ((px - ax) * ex + (py - ay) * ey) / ee if ee > 0.0 else 0.0
                t = min(max(t, 0.0), 1.0)
                dmin2 = min(dmin2, (px - ax - t * ex) ** 2 + (py - ay - t * ey) ** 2)
            if not inside or dmin2 < r * r:
                continue
        cx = min(max(int((px - x0) / h), 0), ncx - 1)
        cy = min(max(int((py - y0) / h), 0), ncy - 1)
        ok = True
        for ey in range(max(cy - 1, 0), min(cy + 2, ncy)):
            for ex in range(max(cx - 1, 0), min(cx + 2, ncx)):
                q = head[ey * ncx + ex]
                while q >= 0:
                    rr = r + rad[q]
                    if (px - placed[q, 0]) ** 2 + (py - placed[q, 1]) ** 2 < rr * rr:
                        ok = False
                        break
                    q = nxt[q]
                if not ok:
                    break
            if not ok:
                break
        if not ok:
            continue
        placed[n_placed, 0] = px
        placed[n_placed, 1] = py
        cell = cy * ncx + cx
        nxt[n_placed] = head[cell]
        head[cell] = n_placed
        n_placed += 1
    return n_placed, used


@njit(cache=True)
def _owner(bounds, t, j):
    """The chunk after ``t`` whose rows hold disk ``j`` (j ≥ bounds[t + 1])."""
    u = t + 1
    while bounds[u + 1] <= j:
        u += 1
    return u


@njit(cache=True)
def make_chunks(nb_start, nb_j, wc_idx, wc_n, bounds, cross_start, cross, wc_bounds):
    """Split the disks into T = len(bounds) − 1 contiguous chunks for the threaded force loop.

    ``bounds[t]:bounds[t + 1]`` are the rows of chunk t, balanced by disks +
    listed pairs.  A pair whose j lies in a later chunk (the half list has
    j > i) is a *cross* pair: ``cross[cross_start[u]:cross_start[u + 1]]``
    lists, in list order, the cross pairs whose j is in chunk u, and
    ``wc_bounds[t]:wc_bounds[t + 1]`` the wall candidates of chunk t.  Fixed
    for a given list and T, so the threaded sums are reproducible.
    """
    n = nb_start.shape[0] - 1
    nt = bounds.shape[0] - 1
    total = n + nb_start[n]
    i = 0
    bounds[0] = 0
    for t in range(1, nt):
        target = (t * total) // nt
        while i < n and i + nb_start[i] < target:
            i += 1
        bounds[t] = i
    bounds[nt] = n
    for t in range(nt + 1):
        cross_start[t] = 0
    for t in range(nt):
        end = bounds[t + 1]
        u = t + 1
        for k in range(nb_start[bounds[t]], nb_start[end]):
            j = nb_j[k]
            if j >= end:
                cross_start[_owner(bounds, t, j) + 1] += 1
    for t in range(nt):
        cross_start[t + 1] += cross_start[t]
    fill = cross_start[:nt].copy()
    for t in range(nt):
        end = bounds[t + 1]
        for k in range(nb_start[bounds[t]], nb_start[end]):
            j = nb_j[k]
            if j >= end:
                u = _owner(bounds, t, j)
                cross[fill[u]] = k
                fill[u] += 1
    c = 0
    for t in range(nt):
        while c < wc_n and wc_idx[c] < bounds[t]:
            c += 1
        wc_bounds[t] = c
    wc_bounds[nt] = wc_n
