"""numba kernels of the disk DEM (no Python objects inside).

Everything here works on flat numpy arrays in the *internal* particle order,
which is re-sorted by cell at every neighbour-list rebuild so that particles
close in space are close in memory.  ``ids[a]`` is the original index of the
particle stored at slot ``a``.  The Python wrappers in :mod:`screenfem.dem.system`
own validation, buffer sizes, progress and I/O; the kernels only return status
codes (see the ``STATUS_*`` constants).

Contact law (one pair, overlap :math:`\\delta = r_i + r_j - |x_i - x_j| > 0`,
:math:`R = r_i r_j / (r_i + r_j)`, contact radius :math:`a = \\sqrt{R\\delta}`):

.. math::

    F_n = k_n a \\delta - \\gamma_n m_\\mathrm{eff} a\\, v_n, \\qquad
    \\mathbf F_t = -k_t a\\, \\boldsymbol\\xi - x_{\\gamma t}\\gamma_n m_\\mathrm{eff} a\\,
    \\mathbf v_t, \\qquad |\\mathbf F_t| \\le \\mu |F_n|,

i.e. LAMMPS ``pair_style granular`` with ``hertz``, ``damping viscoelastic`` and
``tangential mindlin`` (history :math:`\\boldsymbol\\xi` = accumulated tangential
displacement, rotated into the current tangent plane every step).  Walls use
the same law with :math:`R = r_i`, :math:`m_\\mathrm{eff} = m_i` and a lever arm
:math:`r_i` (LAMMPS ``fix wall/gran``).
"""

import math

import numpy as np
from numba import njit

STATUS_OK = 0
STATUS_NEIGHBOR_OVERFLOW = 1
STATUS_WALL_OVERFLOW = 2
STATUS_BLOWUP = 3
STATUS_GRID_TOO_SMALL = 4
STATUS_FIRE_STALLED = 5
STATUS_CONVERGED = 10

WALL_NONE = -1
WALL_CIRCLE = 0
WALL_POLYGON = 1

# law array layout
LAW_KN, LAW_KT, LAW_GN, LAW_XGT, LAW_MU, LAW_DT, LAW_OVERLAP_LIMIT = 0, 1, 2, 3, 4, 5, 6
# fire parameter layout
FP_DTMAX, FP_DTMIN, FP_NDELAY, FP_FINC, FP_FDEC, FP_ALPHA0, FP_FALPHA, FP_NNEGMAX = range(8)
# fire state layout: dt, alpha, n_pos, n_neg, steps_total
FS_DT, FS_ALPHA, FS_NPOS, FS_NNEG, FS_STEPS = range(5)


# FMA contraction only: keeps NaN/inf semantics (blow-up detection relies on them)
_FAST = {"contract"}


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def contact(nx, ny, delta, reff, meff, vrx, vry, wsum, xix, xiy, dt, kn, kt, gn, xgt, mu, update):
    """Hertz–Mindlin force on body i; returns (F_n, F_tx, F_ty, xi_x, xi_y).

    ``(nx, ny)`` points from j (or the wall) to i, ``(vrx, vry)`` = v_i − v_j,
    ``wsum`` = r_i ω_i + r_j ω_j.  With ``update`` the tangential history is
    advanced by one step ``dt``.  A zero-gap contact (a = 0) has zero normal
    and tangential stiffness; the history is then reset instead of being
    divided by k_t·a (the NaN of LAMMPS's plain ``mindlin``).

    Every condition is a select (both sides evaluated, the divisions and
    roots of an unused side are discarded), so that :func:`pair_law`, which
    calls this in its loop, vectorises.
    """
    a = math.sqrt(reff * delta)
    vn = vrx * nx + vry * ny
    eta = gn * meff * a
    fn = kn * a * delta - eta * vn
    # relative velocity of the contact points, tangential part
    vtx = vrx - vn * nx + wsum * ny
    vty = vry - vn * ny - wsum * nx
    if update:
        # rigid rotation of the contact frame: project, keep the magnitude
        rsh = xix * nx + xiy * ny
        mag2 = xix * xix + xiy * xiy
        px = xix - rsh * nx
        py = xiy - rsh * ny
        pm2 = px * px + py * py
        s = math.sqrt(mag2 / pm2)
        s = s if pm2 > 0.0 else 0.0
        xix = px * s if rsh != 0.0 else xix
        xiy = py * s if rsh != 0.0 else xiy
        xix += vtx * dt
        xiy += vty * dt
    ka = kt * a
    etat = xgt * eta
    ftx = -ka * xix - etat * vtx
    fty = -ka * xiy - etat * vty
    fcrit = mu * abs(fn)
    ft2 = ftx * ftx + fty * fty
    slide = ft2 > fcrit * fcrit
    s = fcrit / math.sqrt(ft2)
    s = s if slide else 1.0
    ftx *= s
    fty *= s
    if update:
        # sliding: the spring is reset to the Coulomb limit
        zx = -(ftx + etat * vtx) / ka
        zy = -(fty + etat * vty) / ka
        xix = (zx if ka > 0.0 else 0.0) if slide else xix
        xiy = (zy if ka > 0.0 else 0.0) if slide else xiy
    return fn, ftx, fty, xix, xiy


@njit(cache=True)
def closest_on_segments(px, py, segs, seg_ids, lo, hi):
    """Closest point to (px, py) over segments ``seg_ids[lo:hi]``: (d², qx, qy)."""
    best = np.inf
    bx = 0.0
    by = 0.0
    for c in range(lo, hi):
        s = seg_ids[c]
        ax = segs[s, 0]
        ay = segs[s, 1]
        ex = segs[s, 2] - ax
        ey = segs[s, 3] - ay
        ee = ex * ex + ey * ey
        t = ((px - ax) * ex + (py - ay) * ey) / ee if ee > 0.0 else 0.0
        t = min(max(t, 0.0), 1.0)
        qx = ax + t * ex
        qy = ay + t * ey
        d2 = (px - qx) ** 2 + (py - qy) ** 2
        if d2 < best:
            best = d2
            bx = qx
            by = qy
    return best, bx, by


@njit(cache=True)
def has_external(f_ext, t_ext):
    """False if every external load is +0.0 (then the force loop need not read them)."""
    for i in range(t_ext.shape[0]):
        for v in (f_ext[i, 0], f_ext[i, 1], t_ext[i]):
            if v != 0.0 or math.copysign(1.0, v) < 0.0:
                return True
    return False


@njit(cache=True, error_model="numpy")
def pair_constants(nb_start, nb_j, rad, mass, nb_rm, nb_i):
    """``nb_rm[:, k]`` = (R_eff, m_eff) of listed pair k, the same expressions as
    :func:`contact_stats` uses, so that the force loop divides less, and
    ``nb_i[k]`` = its row (disk i).  One row per constant: the gather of the
    serial pass streams m_eff alone (28 → 24 ns per disk at N = 4000, measured
    against interleaved pairs)."""
    n = rad.shape[0]
    for i in range(n):
        ri = rad[i]
        mi = mass[i]
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            rj = rad[j]
            mj = mass[j]
            nb_rm[0, k] = ri * rj / (ri + rj)
            nb_rm[1, k] = mi * mj / (mi + mj)
            nb_i[k] = i


# ---------------------------------------------------------------------------
# The serial force pass with history update, in three sweeps: pair_gather
# packs the touching pairs into contiguous field rows (and resets the history of
# the others), pair_law applies the contact law to the records (LLVM turns it
# into 4-wide AVX2 code), pair_scatter writes the histories back and sums the
# forces onto the disks in the order of pair_rows. LLVM did not vectorise the
# law while it read the disks through the indices i, j (no gathers), nor
# while its outputs were stored under a condition; on flat records with
# unconditional stores it does (one contact law, :func:`contact`, serves both:
# written with selects, it is inlined and vectorised). Results agree with
# pair_rows to a few ulp (which products are fused into FMAs differs between
# vector and scalar code). Measured per disk on a jammed packing of 16000
# disks (2.1 listed pairs, 1.45 touching): 89 ns (pair_rows) against 68 ns
# (gather 28, law 14, scatter 19); packing only the touching pairs keeps lists
# with few contacts (the hot lattice of bench_dem: 2× slower without) from
# paying the law for the others. The gather reads disk j's state from one
# record (pack_disks: x, v, r, ω in one 48-byte row instead of four arrays) and
# m_eff from a row of its own; the scatter sums into per-disk (F, τ) records:
# the whole pass 3–7 % faster at N = 1000–16000 (measured in one process
# against the four arrays), with bit-identical results.
# The pass visits the pairs touching-first (partition_pairs, redone at every
# rebuild and kernel entry), so that the gather's touching test is predicted:
# in list order it mispredicted for about a third of the pairs, and once disk
# j's record misses L2 (N ≥ 16000) every mispredict waited for that load. The
# pairs' disks, m_eff and histories are copied into that order (p_i, p_j,
# p_meff, p_xi), so that the pass reads them in sequence; the histories go back
# to the list when a stepping loop returns or rebuilds (history_back). Gather
# alone, jammed packings, ns per disk at N = 1000 / 4000 / 16000 / 64000: 12.4 /
# 13.5 / 25.7 / 36.1 in list order, 11.4 / 12.9 / 13.5 / 13.2 touching-first
# (one process); through the pair's list index instead of copies, 16 / 17–18 /
# 17–19 / 19 (and 10 % slower on the hot lattice, where few pairs touch).
# ---------------------------------------------------------------------------
#: Fields of a record of pair_gather / pair_law (rows of ``pin``): dx, dy, r_i,
#: r_j, v_x, v_y, r_i ω_i + r_j ω_j, m_eff, ξ_x, ξ_y (R_eff is recomputed from
#: r_i, r_j in the law: one stream less, 32 → 28 ns per disk at N = 16000). One
#: row per field (not one record per row): interleaved records of 11 or 12
#: doubles were not vectorised.
PAIR_IN = 10
#: Fields of a result of pair_law (rows of ``pout``): F_x, F_y, lever_i·z,
#: lever_j·z, ξ_x, ξ_y.
PAIR_OUT = 6


#: Fields of a disk's record (rows of ``disk``, see :func:`pack_disks`): x, y,
#: v_x, v_y, r, ω.
DISK_REC = 6


@njit(cache=True)
def pack_disks(pos, vel, omg, rad, disk):
    """``disk[a]`` = (x, y, v_x, v_y, r, ω) of disk a: what :func:`pair_gather` reads of
    a disk j, in one or two cache lines instead of four (one per array)."""
    for a in range(pos.shape[0]):
        disk[a, 0] = pos[a, 0]
        disk[a, 1] = pos[a, 1]
        disk[a, 2] = vel[a, 0]
        disk[a, 3] = vel[a, 1]
        disk[a, 4] = rad[a]
        disk[a, 5] = omg[a]


@njit(cache=True, inline="always")
def _touches(i, j, pos, rad):
    """Whether disks i and j overlap (the test of :func:`pair_gather`)."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    rs = rad[i] + rad[j]
    return dx * dx + dy * dy < rs * rs


@njit(cache=True)
def partition_pairs(nb_i, nb_j, meff, nb_xi, pos, rad, perm, p_i, p_j, p_meff, p_xi):
    """The order in which the serial force pass visits the listed pairs: those
    touching now first, then the others, each part in list order.

    ``perm[q]`` (int32) is the list index of the q-th pair visited; ``p_i``,
    ``p_j``, ``p_meff`` and ``p_xi`` (as long as ``nb_i``, the listed pairs)
    hold its disks, m_eff and history in that order: the force pass works on
    these alone, and :func:`history_back` returns the histories to the list.
    Returns the number of touching pairs.  In a packing, contacts form
    and break rarely between two calls (every list rebuild and every entry to a
    stepping loop), so the gather's touching test then almost always takes the
    branch it took for the pair before.
    """
    m = nb_i.shape[0]
    nt = 0
    for k in range(m):
        nt += np.int64(_touches(nb_i[k], nb_j[k], pos, rad))
    a = 0
    b = nt
    for k in range(m):
        i = nb_i[k]
        j = nb_j[k]
        if _touches(i, j, pos, rad):
            q = a
            a += 1
        else:
            q = b
            b += 1
        perm[q] = k
        p_i[q] = i
        p_j[q] = j
        p_meff[q] = meff[k]
        p_xi[q, 0] = nb_xi[k, 0]
        p_xi[q, 1] = nb_xi[k, 1]
    return nt


@njit(cache=True)
def history_back(m, perm, p_xi, nb_xi):
    """``nb_xi`` (list order) = the histories ``p_xi`` of the first ``m`` pairs in
    the order of :func:`partition_pairs`."""
    for q in range(m):
        k = perm[q]
        nb_xi[k, 0] = p_xi[q, 0]
        nb_xi[k, 1] = p_xi[q, 1]


@njit(cache=True)
def history_forth(m, perm, nb_xi, p_xi):
    """The inverse of :func:`history_back`: ``p_xi`` = the list's histories in the
    order of :func:`partition_pairs`."""
    for q in range(m):
        k = perm[q]
        p_xi[q, 0] = nb_xi[k, 0]
        p_xi[q, 1] = nb_xi[k, 1]


@njit(cache=True)
def pair_gather(p_i, p_j, p_meff, p_xi, disk, touching, pin):
    """Records of the pairs (in the order of :func:`partition_pairs`) whose disks
    touch; returns their number, or −1 if they do not fit in the buffers (then
    nothing but the zeroed histories has changed).

    ``touching[c]`` = the index q of record c's pair; the history of a pair
    that does not touch is zeroed here (as in :func:`pair_rows`).
    """
    c = 0
    cap = touching.shape[0]
    for q in range(p_i.shape[0]):
        i = p_i[q]
        j = p_j[q]
        dx = disk[i, 0] - disk[j, 0]
        dy = disk[i, 1] - disk[j, 1]
        ri = disk[i, 4]
        rj = disk[j, 4]
        rs = ri + rj
        if dx * dx + dy * dy >= rs * rs:
            p_xi[q, 0] = 0.0
            p_xi[q, 1] = 0.0
            continue
        if c == cap:
            return -1
        pin[0, c] = dx
        pin[1, c] = dy
        pin[2, c] = ri
        pin[3, c] = rj
        pin[4, c] = disk[i, 2] - disk[j, 2]
        pin[5, c] = disk[i, 3] - disk[j, 3]
        pin[6, c] = ri * disk[i, 5] + rj * disk[j, 5]
        pin[7, c] = p_meff[q]
        pin[8, c] = p_xi[q, 0]
        pin[9, c] = p_xi[q, 1]
        touching[c] = q
        c += 1
    return c


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def pair_law(nc, pin, pout, kn, kt, gn, xgt, mu, olim, dt):
    """:func:`contact` with ``update`` on the ``nc`` records of :func:`pair_gather`;
    returns the number of blown-up contacts.

    ``pout[:, c]`` = (F_x, F_y, lever_i·z, lever_j·z, ξ_x, ξ_y) of record c:
    the force on disk i, the torque arms times z = n × F_t (lever = r − δ/2)
    and the advanced history.
    """
    nbad = 0
    for c in range(nc):
        dx = pin[0, c]
        dy = pin[1, c]
        ri = pin[2, c]
        rj = pin[3, c]
        r = math.sqrt(dx * dx + dy * dy)
        delta = ri + rj - r
        nbad += np.int64((r == 0.0) | (delta > olim * min(ri, rj)))
        inv = 1.0 / r
        nx = dx * inv
        ny = dy * inv
        fn, ftx, fty, xix, xiy = contact(
            nx, ny, delta, ri * rj / (ri + rj), pin[7, c], pin[4, c], pin[5, c], pin[6, c],
            pin[8, c], pin[9, c], dt, kn, kt, gn, xgt, mu, True)
        cz = nx * fty - ny * ftx
        pout[0, c] = fn * nx + ftx
        pout[1, c] = fn * ny + fty
        pout[2, c] = (ri - 0.5 * delta) * cz
        pout[3, c] = (rj - 0.5 * delta) * cz
        pout[4, c] = xix
        pout[5, c] = xiy
    return nbad


@njit(cache=True)
def pair_scatter(nc, touching, nb_i, nb_j, nb_xi, pout, frc, trq, f_ext, t_ext, ext, load):
    """frc/trq = external loads (zero unless ``ext``) + the forces of :func:`pair_law`,
    summed in record order (a disk's pairs in list order, as in :func:`pair_rows`,
    unless a contact formed since :func:`partition_pairs`); the histories written
    back.  ``nb_i``, ``nb_j``, ``nb_xi`` are the pairs' disks and histories in
    the order ``touching`` indexes (those of :func:`pair_gather`).

    The sums run in ``load`` (N, ≥ 3) = (F_x, F_y, τ) per disk, one cache line
    per disk j instead of two (frc and trq), and are copied out at the end.
    """
    n = frc.shape[0]
    for a in range(n):
        if ext:
            load[a, 0] = f_ext[a, 0]
            load[a, 1] = f_ext[a, 1]
            load[a, 2] = t_ext[a]
        else:
            load[a, 0] = 0.0
            load[a, 1] = 0.0
            load[a, 2] = 0.0
    row = -1
    fxi = 0.0
    fyi = 0.0
    ti = 0.0
    for c in range(nc):
        k = touching[c]
        i = nb_i[k]
        if i != row:
            if row >= 0:  # the row's own sum goes on after all its pairs, as in pair_rows
                load[row, 0] += fxi
                load[row, 1] += fyi
                load[row, 2] += ti
            row = i
            fxi = 0.0
            fyi = 0.0
            ti = 0.0
        j = nb_j[k]
        fx = pout[0, c]
        fy = pout[1, c]
        fxi += fx
        fyi += fy
        load[j, 0] -= fx
        load[j, 1] -= fy
        ti -= pout[2, c]
        load[j, 2] -= pout[3, c]
        nb_xi[k, 0] = pout[4, c]
        nb_xi[k, 1] = pout[5, c]
    if row >= 0:
        load[row, 0] += fxi
        load[row, 1] += fyi
        load[row, 2] += ti
    for a in range(n):
        frc[a, 0] = load[a, 0]
        frc[a, 1] = load[a, 1]
        trq[a] = load[a, 2]


# error_model="numpy": every division below is guarded, so the ZeroDivisionError
# checks of the Python model only cost branches
@njit(cache=True, fastmath=_FAST, error_model="numpy")
def pair_rows(lo, end, pos, vel, omg, rad, frc, trq, f_ext, t_ext, nb_start, nb_j, nb_xi,
              nb_rm, spill, law, dt, update, ext):
    """Pair forces of the rows ``lo:end`` of the half list; returns a status code.

    ``frc``/``trq`` of disks ``lo:end`` start from their external loads (zero
    unless ``ext``, see :func:`has_external`) and get every pair force of
    these rows on them; the reaction on a disk j ≥ ``end`` (another chunk's)
    goes to ``spill[k]`` = (F_x, F_y, τ_j, 1) instead (``spill[k, 3]`` = 0:
    no force), for :func:`add_spills`.  ``nb_rm`` holds the pair constants
    of :func:`pair_constants`; ``update`` advances the histories by ``dt``.
    """
    kn = law[LAW_KN]
    kt = law[LAW_KT]
    gn = law[LAW_GN]
    xgt = law[LAW_XGT]
    mu = law[LAW_MU]
    olim = law[LAW_OVERLAP_LIMIT]
    status = STATUS_OK
    # frc[lo:ini + 1] hold their external loads: every disk is initialised
    # just before its first update (the same sums, in the same order, as a
    # separate initialising pass), while its cache line is needed anyway
    ini = lo - 1
    for i in range(lo, end):
        if i > ini:
            ini = i
            if ext:
                frc[i, 0] = f_ext[i, 0]
                frc[i, 1] = f_ext[i, 1]
                trq[i] = t_ext[i]
            else:
                frc[i, 0] = 0.0
                frc[i, 1] = 0.0
                trq[i] = 0.0
        xi0 = pos[i, 0]
        yi0 = pos[i, 1]
        ri = rad[i]
        fxi = 0.0
        fyi = 0.0
        ti = 0.0
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx = xi0 - pos[j, 0]
            dy = yi0 - pos[j, 1]
            rj = rad[j]
            rs = ri + rj
            r2 = dx * dx + dy * dy
            if r2 >= rs * rs:
                nb_xi[k, 0] = 0.0
                nb_xi[k, 1] = 0.0
                if j >= end:
                    spill[k, 3] = 0.0
                continue
            r = math.sqrt(r2)
            delta = rs - r
            if r == 0.0 or delta > olim * min(ri, rj):
                status = STATUS_BLOWUP
                if j >= end:
                    spill[k, 3] = 0.0
                continue
            inv = 1.0 / r
            nx = dx * inv
            ny = dy * inv
            fn, ftx, fty, xa, xb = contact(
                nx, ny, delta, nb_rm[0, k], nb_rm[1, k],
                vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1], ri * omg[i] + rj * omg[j],
                nb_xi[k, 0], nb_xi[k, 1], dt, kn, kt, gn, xgt, mu, update)
            if update:
                nb_xi[k, 0] = xa
                nb_xi[k, 1] = xb
            fx = fn * nx + ftx
            fy = fn * ny + fty
            fxi += fx
            fyi += fy
            if j < end:
                # the load set-up is written out twice on purpose: a shared
                # @njit(inline="always") helper halved this kernel's speed (measured)
                while ini < j:
                    ini += 1
                    if ext:
                        frc[ini, 0] = f_ext[ini, 0]
                        frc[ini, 1] = f_ext[ini, 1]
                        trq[ini] = t_ext[ini]
                    else:
                        frc[ini, 0] = 0.0
                        frc[ini, 1] = 0.0
                        trq[ini] = 0.0
                frc[j, 0] -= fx
                frc[j, 1] -= fy
                cz = nx * fty - ny * ftx
                ti -= (ri - 0.5 * delta) * cz
                trq[j] -= (rj - 0.5 * delta) * cz
            else:
                cz = nx * fty - ny * ftx
                ti -= (ri - 0.5 * delta) * cz
                spill[k, 0] = fx
                spill[k, 1] = fy
                spill[k, 2] = (rj - 0.5 * delta) * cz
                spill[k, 3] = 1.0
        frc[i, 0] += fxi
        frc[i, 1] += fyi
        trq[i] += ti
    return status


@njit(cache=True)
def add_spills(cross, c0, c1, nb_j, spill, frc, trq):
    """Add the spilled reactions of pairs ``cross[c0:c1]`` (in that order) to their disks j."""
    for q in range(c0, c1):
        k = cross[q]
        if spill[k, 3] != 0.0:
            j = nb_j[k]
            frc[j, 0] -= spill[k, 0]
            frc[j, 1] -= spill[k, 1]
            trq[j] -= spill[k, 2]


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def wall_range(c0, c1, pos, vel, omg, rad, mass, frc, trq, wall_kind, wall_geom, wc_idx,
               wc_start, wc_seg, segs, w_xi, law, dt, update):
    """Wall forces of the wall candidates ``c0:c1``, added to frc/trq; returns a status."""
    kn = law[LAW_KN]
    kt = law[LAW_KT]
    gn = law[LAW_GN]
    xgt = law[LAW_XGT]
    mu = law[LAW_MU]
    olim = law[LAW_OVERLAP_LIMIT]
    status = STATUS_OK
    if wall_kind == WALL_NONE:
        return status
    for c in range(c0, c1):
        i = wc_idx[c]
        ri = rad[i]
        if wall_kind == WALL_CIRCLE:
            dx = pos[i, 0] - wall_geom[0]
            dy = pos[i, 1] - wall_geom[1]
            rr = math.sqrt(dx * dx + dy * dy)
            d = wall_geom[2] - rr
            if d >= ri or rr == 0.0:
                w_xi[i, 0] = 0.0
                w_xi[i, 1] = 0.0
                continue
            nx = -dx / rr
            ny = -dy / rr
        else:
            d2, qx, qy = closest_on_segments(pos[i, 0], pos[i, 1], segs, wc_seg,
                                             wc_start[c], wc_start[c + 1])
            if d2 >= ri * ri or d2 == 0.0:
                w_xi[i, 0] = 0.0
                w_xi[i, 1] = 0.0
                continue
            d = math.sqrt(d2)
            nx = (pos[i, 0] - qx) / d
            ny = (pos[i, 1] - qy) / d
        delta = ri - d
        if delta > olim * ri:
            status = STATUS_BLOWUP
            continue
        fn, ftx, fty, xa, xb = contact(
            nx, ny, delta, ri, mass[i], vel[i, 0], vel[i, 1], ri * omg[i],
            w_xi[i, 0], w_xi[i, 1], dt, kn, kt, gn, xgt, mu, update)
        if update:
            w_xi[i, 0] = xa
            w_xi[i, 1] = xb
        frc[i, 0] += fn * nx + ftx
        frc[i, 1] += fn * ny + fty
        trq[i] -= ri * (nx * fty - ny * ftx)
    return status


@njit(cache=True)
def compute_forces(pos, vel, omg, rad, mass, frc, trq, f_ext, t_ext,
                   nb_start, nb_j, nb_xi, nb_rm, wall_kind, wall_geom, wc_n, wc_idx, wc_start,
                   wc_seg, segs, w_xi, law, dt, update, ext, touching, pin, pout, disk,
                   perm, p_i, p_j, p_meff, p_xi, pending):
    """All contact and wall forces and torques, serially; returns a status code.

    ``frc`` (N, 2) and ``trq`` (N,) are overwritten, external loads included
    if ``ext`` (else they are taken as zero, see :func:`has_external`).
    ``nb_rm`` holds the pair constants of :func:`pair_constants`.
    ``touching`` (P,) int32, ``pin`` (PAIR_IN, P), ``pout`` (PAIR_OUT, P) and
    ``disk`` (N, DISK_REC) are the buffers of the three-sweep pass (every MD
    and FIRE step: ``update``). It works on the pairs in the order of
    :func:`partition_pairs` (``perm``, ``p_i``, ``p_j``, ``p_meff``, ``p_xi``)
    and sets ``pending[0]`` = 1: the histories are then those in ``p_xi``, and
    the caller runs :func:`history_back` before anything reads ``nb_xi``.  A
    force evaluation that leaves the history alone, or whose touching pairs
    outnumber the buffers (more than 4 per disk), takes :func:`pair_rows`.
    """
    n = pos.shape[0]
    nc = -1
    if update:
        m = nb_start[n]
        pack_disks(pos, vel, omg, rad, disk)
        nc = pair_gather(p_i[:m], p_j, p_meff, p_xi, disk, touching, pin)
        pending[0] = 1
    if nc >= 0:
        nbad = pair_law(nc, pin, pout, law[LAW_KN], law[LAW_KT], law[LAW_GN], law[LAW_XGT],
                        law[LAW_MU], law[LAW_OVERLAP_LIMIT], dt)
        # the disk records are done with after the gather: the scatter sums into them
        pair_scatter(nc, touching, p_i, p_j, p_xi, pout, frc, trq, f_ext, t_ext, ext, disk)
        st = STATUS_BLOWUP if nbad > 0 else STATUS_OK
    else:
        if pending[0] != 0:
            history_back(nb_start[n], perm, p_xi, nb_xi)
            pending[0] = 0
        st = pair_rows(0, n, pos, vel, omg, rad, frc, trq, f_ext, t_ext, nb_start, nb_j, nb_xi,
                       nb_rm, w_xi, law, dt, update, ext)
        if update:  # the pass's own copies follow
            history_forth(nb_start[n], perm, nb_xi, p_xi)
    sw = wall_range(0, wc_n, pos, vel, omg, rad, mass, frc, trq, wall_kind, wall_geom, wc_idx,
                    wc_start, wc_seg, segs, w_xi, law, dt, update)
    return st if st != STATUS_OK else sw


# error_model="numpy": contact (inlined) evaluates both sides of its selects,
# divisions by zero included, and discards the unused one
@njit(cache=True, error_model="numpy")
def contact_stats(particles, nlist, wall, law, z, pairs, pair_f, wall_ids, wall_f):
    """Contact network and virial at the current state (history not advanced).

    Fills ``z`` (N,) contacts per disk (walls included), ``pairs`` (M, 2)
    slots with ``pair_f`` (M, 4) = (F_n, F_tx, F_ty, δ), ``wall_ids`` and
    ``wall_f`` (W, 4) likewise.  Returns (n_pairs, n_wall, Σ r_ij·F_ij,
    Σ_wall d_i F_n, Σ_wall F_n, Σ δ/(r_i + r_j), elastic normal energy).
    """
    pos, vel, omg, rad, mass, inertia, frc, trq, f_ext, t_ext, ids, w_xi, x_ref = particles
    nb_start, nb_j, nb_xi = nlist[0], nlist[1], nlist[2]
    kind_and_count, wall_geom, wc_idx, wc_start, wc_seg, segs, seg_cell_start, seg_cell = wall
    n = pos.shape[0]
    kn = law[LAW_KN]
    kt = law[LAW_KT]
    gn = law[LAW_GN]
    xgt = law[LAW_XGT]
    mu = law[LAW_MU]
    dt = law[LAW_DT]
    for i in range(n):
        z[i] = 0
    m = 0
    vir = 0.0
    ratio = 0.0
    energy = 0.0
    for i in range(n):
        ri = rad[i]
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            rj = rad[j]
            rs = ri + rj
            r2 = dx * dx + dy * dy
            if r2 >= rs * rs or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            delta = rs - r
            nx = dx / r
            ny = dy / r
            reff = ri * rj / rs
            fn, ftx, fty, xa, xb = contact(
                nx, ny, delta, reff, mass[i] * mass[j] / (mass[i] + mass[j]),
                vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1], ri * omg[i] + rj * omg[j],
                nb_xi[k, 0], nb_xi[k, 1], dt, kn, kt, gn, xgt, mu, False)
            vir += dx * (fn * nx + ftx) + dy * (fn * ny + fty)
            ratio += delta / rs
            energy += 0.4 * kn * math.sqrt(reff) * delta ** 2.5
            z[i] += 1
            z[j] += 1
            if m < pairs.shape[0]:
                pairs[m, 0] = i
                pairs[m, 1] = j
                pair_f[m, 0] = fn
                pair_f[m, 1] = ftx
                pair_f[m, 2] = fty
                pair_f[m, 3] = delta
            m += 1
    nw = 0
    virw = 0.0
    fsum = 0.0
    if kind_and_count[0] != WALL_NONE:
        for c in range(kind_and_count[1]):
            i = wc_idx[c]
            ri = rad[i]
            if kind_and_count[0] == WALL_CIRCLE:
                dx = pos[i, 0] - wall_geom[0]
                dy = pos[i, 1] - wall_geom[1]
                rr = math.sqrt(dx * dx + dy * dy)
                d = wall_geom[2] - rr
                if d >= ri or rr == 0.0:
                    continue
                nx = -dx / rr
                ny = -dy / rr
            else:
                d2, qx, qy = closest_on_segments(pos[i, 0], pos[i, 1], segs, wc_seg,
                                                 wc_start[c], wc_start[c + 1])
                if d2 >= ri * ri or d2 == 0.0:
                    continue
                d = math.sqrt(d2)
                nx = (pos[i, 0] - qx) / d
                ny = (pos[i, 1] - qy) / d
            delta = ri - d
            fn, ftx, fty, xa, xb = contact(
                nx, ny, delta, ri, mass[i], vel[i, 0], vel[i, 1], ri * omg[i],
                w_xi[i, 0], w_xi[i, 1], dt, kn, kt, gn, xgt, mu, False)
            # branch vector centre -> wall point is -d n
            virw += d * fn
            fsum += fn
            energy += 0.4 * kn * math.sqrt(ri) * delta ** 2.5
            z[i] += 1
            if nw < wall_ids.shape[0]:
                wall_ids[nw] = i
                wall_f[nw, 0] = fn
                wall_f[nw, 1] = ftx
                wall_f[nw, 2] = fty
                wall_f[nw, 3] = delta
            nw += 1
    return m, nw, vir, virw, fsum, ratio, energy
