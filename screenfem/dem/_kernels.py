"""numba kernels of the disk DEM: the stepping loops (MD, FIRE) and the public entry points.

Everything here works on flat numpy arrays in the *internal* particle order,
which is re-sorted along a Z-order curve of cells at every neighbour-list
rebuild, so that disks close in space are close in memory.  ``ids[a]`` is the
original index of the disk stored at slot ``a``.  The Python wrappers in
:mod:`screenfem.dem.system` own validation, buffer sizes, progress and I/O; the
kernels only return status codes (``STATUS_*``).  The contact law lives in
:mod:`screenfem.dem._kernels_contact`, the neighbour search in
:mod:`screenfem.dem._kernels_lists`.
"""

import math

import numpy as np
from numba import njit

from screenfem.dem._kernels_contact import (  # noqa: F401  (re-exported entry points)
    FP_ALPHA0,
    FP_DTMAX,
    FP_DTMIN,
    FP_FALPHA,
    FP_FDEC,
    FP_FINC,
    FP_NDELAY,
    FP_NNEGMAX,
    FS_ALPHA,
    FS_DT,
    FS_NNEG,
    FS_NPOS,
    FS_STEPS,
    LAW_DT,
    LAW_OVERLAP_LIMIT,
    STATUS_BLOWUP,
    STATUS_CONVERGED,
    STATUS_FIRE_STALLED,
    STATUS_OK,
    closest_on_segments,
    compute_forces,
    contact,
    contact_stats,
)
from screenfem.dem._kernels_lists import rebuild, rsa_place  # noqa: F401


@njit(cache=True)
def kinetic_energy(vel, omg, mass, inertia):
    """Translational + rotational kinetic energy."""
    e = 0.0
    for i in range(vel.shape[0]):
        e += 0.5 * mass[i] * (vel[i, 0] ** 2 + vel[i, 1] ** 2) + 0.5 * inertia[i] * omg[i] ** 2
    return e


# ---------------------------------------------------------------------------
# Loops over steps.  State travels as three tuples of arrays:
#   particles = (pos, vel, omg, rad, mass, inertia, frc, trq, f_ext, t_ext, ids, w_xi, x_ref)
#   nlist     = (nb_start, nb_j, nb_xi, old_start, old_j, old_xi,
#                grid, cell_rank, cell_start, order, itmp, ftmp, counters)
#   wall      = (kind_and_count, wall_geom, wc_idx, wc_start, wc_seg, segs,
#                seg_cell_start, seg_cell)
# counters = int64[4]: (pairs needed, wall entries needed, rebuilds, unused);
# kind_and_count = int64[2]: (wall kind, number of wall candidates).
# ---------------------------------------------------------------------------


@njit(cache=True)
def _rebuild_all(particles, nlist, wall, skin):
    pos, vel, omg, rad, mass, inertia, frc, trq, f_ext, t_ext, ids, w_xi, x_ref = particles
    (nb_start, nb_j, nb_xi, old_start, old_j, old_xi,
     grid, cell_rank, cell_start, order, itmp, ftmp, counters) = nlist
    kind_and_count, wall_geom, wc_idx, wc_start, wc_seg, segs, seg_cell_start, seg_cell = wall
    st, k, nc, m = rebuild(pos, vel, omg, rad, mass, inertia, frc, trq, f_ext, t_ext, ids, w_xi,
                           x_ref, nb_start, nb_j, nb_xi, old_start, old_j, old_xi,
                           grid, cell_rank, cell_start, order, itmp, ftmp,
                           kind_and_count[0], wall_geom, wc_idx, wc_start, wc_seg, segs,
                           seg_cell_start, seg_cell, skin)
    counters[0] = k
    counters[1] = m
    counters[2] += 1
    kind_and_count[1] = nc
    return st


@njit(cache=True)
def _forces_all(particles, nlist, wall, law, dt, update):
    pos, vel, omg, rad, mass, inertia, frc, trq, f_ext, t_ext, ids, w_xi, x_ref = particles
    nb_start, nb_j, nb_xi = nlist[0], nlist[1], nlist[2]
    kind_and_count, wall_geom, wc_idx, wc_start, wc_seg, segs, seg_cell_start, seg_cell = wall
    return compute_forces(pos, vel, omg, rad, mass, frc, trq, f_ext, t_ext,
                          nb_start, nb_j, nb_xi, kind_and_count[0], wall_geom,
                          kind_and_count[1], wc_idx, wc_start, wc_seg, segs, w_xi, law, dt,
                          update)


@njit(cache=True)
def refresh(particles, nlist, wall, law, skin):
    """Rebuild lists and evaluate forces without advancing the history."""
    st = _rebuild_all(particles, nlist, wall, skin)
    if st != STATUS_OK:
        return st
    return _forces_all(particles, nlist, wall, law, law[LAW_DT], False)


@njit(cache=True)
def _max_step2(rad, law):
    rmin = np.inf
    for i in range(rad.shape[0]):
        rmin = min(rmin, rad[i])
    # a disk that moves by more than this in one step has left the linear regime
    return (law[LAW_OVERLAP_LIMIT] * rmin) ** 2


@njit(cache=True)
def run_md(particles, nlist, wall, law, skin, nsteps, drag):
    """Velocity-Verlet (LAMMPS ``nve/sphere disc``) for ``nsteps``; forces valid on entry.

    ``drag`` (1/s) is a global viscous damping applied exactly, v ← v·e^{−drag·dt/2}
    at each half kick (ω likewise); 0 leaves the dynamics untouched bit for bit.
    Returns (status, steps done).
    """
    pos, vel, omg, rad, mass, inertia, frc, trq, f_ext, t_ext, ids, w_xi, x_ref = particles
    n = pos.shape[0]
    dt = law[LAW_DT]
    half = 0.5 * dt
    decay = math.exp(-drag * half)
    lim2 = (0.5 * skin) ** 2
    jump2 = _max_step2(rad, law)
    for step in range(nsteps):
        need = False
        bad = False
        for i in range(n):
            dtfm = half / mass[i]
            vel[i, 0] = decay * vel[i, 0] + dtfm * frc[i, 0]
            vel[i, 1] = decay * vel[i, 1] + dtfm * frc[i, 1]
            omg[i] = decay * omg[i] + half / inertia[i] * trq[i]
            dx = dt * vel[i, 0]
            dy = dt * vel[i, 1]
            if not (dx * dx + dy * dy <= jump2):
                bad = True
            pos[i, 0] += dx
            pos[i, 1] += dy
            ex = pos[i, 0] - x_ref[i, 0]
            ey = pos[i, 1] - x_ref[i, 1]
            if ex * ex + ey * ey > lim2:
                need = True
        if bad:
            return STATUS_BLOWUP, step
        if need:
            st = _rebuild_all(particles, nlist, wall, skin)
            if st != STATUS_OK:
                return st, step
        st = _forces_all(particles, nlist, wall, law, dt, True)
        if st != STATUS_OK:
            return st, step
        for i in range(n):
            dtfm = half / mass[i]
            vel[i, 0] = decay * (vel[i, 0] + dtfm * frc[i, 0])
            vel[i, 1] = decay * (vel[i, 1] + dtfm * frc[i, 1])
            omg[i] = decay * (omg[i] + half / inertia[i] * trq[i])
    return STATUS_OK, nsteps


@njit(cache=True)
def residuals(frc, trq):
    """(max |F_i|, max |τ_i|) over all disks."""
    f2 = 0.0
    tm = 0.0
    for i in range(frc.shape[0]):
        f2 = max(f2, frc[i, 0] ** 2 + frc[i, 1] ** 2)
        tm = max(tm, abs(trq[i]))
    return math.sqrt(f2), tm


@njit(cache=True)
def run_fire(particles, nlist, wall, law, skin, fp, fs, ftol, ttol, nsteps):
    """FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020),
    doi:10.1016/j.commatsci.2020.109584) on translations and rotations.

    Semi-implicit Euler; the mixing acts separately on (v, F) and (ω, τ), the
    power P = F·v + τ·ω is common.  Contact damping stays on.  Forces valid
    on entry; ``fs`` (FIRE state) is updated in place so that consecutive
    calls continue exactly.  Converged when every |F_i| < ``ftol`` and every
    |τ_i| < ``ttol``.  Returns (status, steps done).
    """
    pos, vel, omg, rad, mass, inertia, frc, trq, f_ext, t_ext, ids, w_xi, x_ref = particles
    n = pos.shape[0]
    lim2 = (0.5 * skin) ** 2
    jump2 = _max_step2(rad, law)
    ndelay = fp[FP_NDELAY]
    for step in range(nsteps):
        fmax, tmax = residuals(frc, trq)
        if fmax < ftol and tmax < ttol:
            return STATUS_CONVERGED, step
        if not (fmax < np.inf):
            return STATUS_BLOWUP, step
        p = 0.0
        for i in range(n):
            p += frc[i, 0] * vel[i, 0] + frc[i, 1] * vel[i, 1] + trq[i] * omg[i]
        dt = fs[FS_DT]
        if p > 0.0:
            fs[FS_NPOS] += 1
            fs[FS_NNEG] = 0
            if fs[FS_NPOS] > ndelay:
                fs[FS_DT] = min(dt * fp[FP_FINC], fp[FP_DTMAX])
                fs[FS_ALPHA] *= fp[FP_FALPHA]
        else:
            fs[FS_NPOS] = 0
            fs[FS_NNEG] += 1
            if fs[FS_NNEG] > fp[FP_NNEGMAX]:
                return STATUS_FIRE_STALLED, step
            if fs[FS_STEPS] >= ndelay:
                fs[FS_DT] = max(dt * fp[FP_FDEC], fp[FP_DTMIN])
                fs[FS_ALPHA] = fp[FP_ALPHA0]
            for i in range(n):
                pos[i, 0] -= 0.5 * dt * vel[i, 0]
                pos[i, 1] -= 0.5 * dt * vel[i, 1]
                vel[i, 0] = 0.0
                vel[i, 1] = 0.0
                omg[i] = 0.0
        dt = fs[FS_DT]
        alpha = fs[FS_ALPHA]
        vv = 0.0
        ff = 0.0
        ww = 0.0
        tt = 0.0
        for i in range(n):
            vel[i, 0] += dt * frc[i, 0] / mass[i]
            vel[i, 1] += dt * frc[i, 1] / mass[i]
            omg[i] += dt * trq[i] / inertia[i]
            vv += vel[i, 0] ** 2 + vel[i, 1] ** 2
            ff += frc[i, 0] ** 2 + frc[i, 1] ** 2
            ww += omg[i] ** 2
            tt += trq[i] ** 2
        cv = alpha * math.sqrt(vv / ff) if ff > 0.0 else 0.0
        cw = alpha * math.sqrt(ww / tt) if tt > 0.0 else 0.0
        need = False
        bad = False
        for i in range(n):
            vel[i, 0] = (1.0 - alpha) * vel[i, 0] + cv * frc[i, 0]
            vel[i, 1] = (1.0 - alpha) * vel[i, 1] + cv * frc[i, 1]
            omg[i] = (1.0 - alpha) * omg[i] + cw * trq[i]
            dx = dt * vel[i, 0]
            dy = dt * vel[i, 1]
            if not (dx * dx + dy * dy <= jump2):
                bad = True
            pos[i, 0] += dx
            pos[i, 1] += dy
            ex = pos[i, 0] - x_ref[i, 0]
            ey = pos[i, 1] - x_ref[i, 1]
            if ex * ex + ey * ey > lim2:
                need = True
        fs[FS_STEPS] += 1
        if bad:
            return STATUS_BLOWUP, step
        if need:
            st = _rebuild_all(particles, nlist, wall, skin)
            if st != STATUS_OK:
                return st, step
        st = _forces_all(particles, nlist, wall, law, dt, True)
        if st != STATUS_OK:
            return st, step
    fmax, tmax = residuals(frc, trq)
    if fmax < ftol and tmax < ttol:
        return STATUS_CONVERGED, nsteps
    return STATUS_OK, nsteps
