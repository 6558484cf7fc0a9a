"""The mutable simulation state and the thin wrapper around the kernels.

:class:`DiskSystem` owns every array the kernels touch (internal, cell-sorted
order), the fixed-capacity buffers and the FIRE state, and turns the
kernels' status codes into exceptions that name the parameter to change.
Everything that leaves it is in the original particle order.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from screenfem.dem._lazy import kernels
from screenfem.dem.containers import CircularContainer, Container, PolygonContainer
from screenfem.dem.errors import BlowUpError, BufferOverflowError, ConvergenceError, DemError
from screenfem.dem.params import ContactLaw, FireParams, Numerics

__all__ = ["ContactNetwork", "DiskSystem", "FireResult"]

# codes mirrored from _kernels, which must not be imported eagerly (numba)
_OK, _NB_OVERFLOW, _WALL_OVERFLOW, _BLOWUP, _GRID, _STALLED, _CONVERGED = 0, 1, 2, 3, 4, 5, 10
_WALL_NONE, _WALL_CIRCLE, _WALL_POLYGON = -1, 0, 1
# record sizes of the serial force pass (PAIR_IN, PAIR_OUT, DISK_REC)
_PAIR_IN, _PAIR_OUT, _DISK_REC = 10, 6, 6
_FIRE = FireParams()


@dataclass(frozen=True)
class FireResult:
    """Outcome of one FIRE relaxation.

    ``max_force`` (N) and ``max_torque`` (N·m) are the largest residuals at
    the end; ``converged`` is True only if both are below the tolerances.
    """

    converged: bool
    steps: int
    max_force: float
    max_torque: float
    ftol: float
    ttol: float


@dataclass(frozen=True)
class ContactNetwork:
    """Contacts and pressures of one configuration (original particle indices).

    Attributes
    ----------
    pairs : (M, 2) int
        Touching pairs (i, j).
    pair_forces : (M, 4) float
        (F_n, F_tx, F_ty, δ) of each pair: normal force (N, >0 repulsive) on
        i, tangential force on i, overlap (length units).
    wall_disks : (W,) int
        Disks touching the wall.
    wall_forces : (W, 4) float
        (F_n, F_tx, F_ty, δ) on each wall-touching disk.
    coordination : (N,) int
        Contacts per disk, wall contacts included.
    pressure_virial : float
        :math:`P = \\frac{1}{2A}(\\sum_{ij} r_{ij}\\cdot F_{ij} + \\sum_w d_i F_{n,i})`
        in N/m, A the container area, d_i the centre–wall distance.
    pressure_wall : float
        Total wall normal force per unit wall length, N/m.
    mean_overlap_ratio : float
        Mean δ/(r_i + r_j) over pair contacts.
    elastic_energy : float
        Σ (2/5) k_n √R δ^{5/2} over all contacts, J.
    """

    pairs: np.ndarray
    pair_forces: np.ndarray
    wall_disks: np.ndarray
    wall_forces: np.ndarray
    coordination: np.ndarray
    pressure_virial: float
    pressure_wall: float
    mean_overlap_ratio: float
    elastic_energy: float


def _wall_arrays(container: Container | None):
    if container is None:
        return _WALL_NONE, np.zeros(3), np.zeros((1, 4))
    if isinstance(container, CircularContainer):
        return (_WALL_CIRCLE, np.array([*container.center, container.radius]),
                np.zeros((1, 4)))
    if isinstance(container, PolygonContainer):
        return _WALL_POLYGON, np.zeros(3), np.ascontiguousarray(container.segments())
    raise TypeError(f"container must be CircularContainer, PolygonContainer or None, "
                    f"got {type(container).__name__}")


def _record_rows(p: int) -> int:
    """Row length (≥ p) of the (fields, P) buffers of the serial force pass.

    Rows a multiple of 4 KiB long put the same record of every field in the
    same L1 cache set (and alias in the store buffer): with P = 4N + 16 = 31·512
    at N = 3964 the force pass took 38 instead of 26 ns per disk (measured).
    Rounded up to 512 and 72 more, the 16 rows start 576 B apart modulo 4 KiB,
    on 16 different sets.
    """
    return 512 * -(-p // 512) + 72


def _morton_rank(ncx: int, ncy: int) -> np.ndarray:
    """Rank of each row-major cell along the Z-order curve, shape (ncx·ncy,)."""
    def spread(v):
        v = v.astype(np.uint64)
        out = np.zeros_like(v)
        for b in range(21):
            out |= ((v >> np.uint64(b)) & np.uint64(1)) << np.uint64(2 * b)
        return out
    cy, cx = np.divmod(np.arange(ncx * ncy, dtype=np.int64), ncx)
    code = spread(cx) | (spread(cy) << np.uint64(1))
    rank = np.empty(ncx * ncy, dtype=np.int64)
    rank[np.argsort(code, kind="stable")] = np.arange(ncx * ncy)
    return rank


class DiskSystem:
    """Disks, container, contact law and the kernels' buffers.

    Parameters
    ----------
    positions : (N, 2)
        Disk centres, length units.
    radii : (N,)
        Disk radii, > 0.
    container
        The fixed wall, or ``None`` for free space (used by conservation tests).
    law, numerics
        Contact law and numerical settings; ``numerics.dt`` must be set.
    threads
        Chunks of the threaded force loop and integrator (numba threads, see
        :attr:`threads`); 1 (default) is the serial path.
    """

    def __init__(self, positions, radii, container: Container | None, law: ContactLaw,
                 numerics: Numerics, threads: int = 1):
        pos = np.array(positions, dtype=np.float64)
        rad = np.array(radii, dtype=np.float64)
        n = rad.shape[0]
        if pos.shape != (n, 2):
            raise ValueError(f"positions must have shape (N, 2) = ({n}, 2), got {pos.shape}")
        if n < 1:
            raise ValueError("need at least one disk")
        if not np.all(np.isfinite(pos)):
            raise ValueError("positions must be finite")
        if not np.all(rad > 0) or not np.all(np.isfinite(rad)):
            bad = rad[~(rad > 0) | ~np.isfinite(rad)][0]
            raise ValueError(f"radius={bad!r} is invalid; valid range: radii > 0")
        if numerics.dt is None:
            raise ValueError("numerics.dt must be set (see ContactLaw.stable_timestep)")
        self.n = n
        self.container = container
        self.law = law
        self.numerics = numerics
        self.dt = float(numerics.dt)
        self.law_array = np.array([law.kn, law.kt, law.gamma_n, law.x_gamma_t, law.mu, self.dt,
                                   numerics.overlap_limit])
        self.pos = pos
        self.vel = np.zeros((n, 2))
        self.omg = np.zeros(n)
        self.rad = rad
        self.mass = np.empty(n)
        self.inertia = np.empty(n)
        self.frc = np.zeros((n, 2))
        self.trq = np.zeros(n)
        self.f_ext = np.zeros((n, 2))
        self.t_ext = np.zeros(n)
        self.ids = np.arange(n, dtype=np.int64)
        self.w_xi = np.zeros((n, 2))
        self.x_ref = pos.copy()
        self._update_masses()
        cap = max(numerics.neighbors_per_disk * n, 16)
        self.nb_start = np.zeros(n + 1, dtype=np.int64)
        self.nb_j = np.zeros(cap, dtype=np.int32)
        self.nb_xi = np.zeros((cap, 2))
        self.old_start = np.zeros(n + 1, dtype=np.int64)
        self.old_j = np.zeros(cap, dtype=np.int32)
        self.old_xi = np.zeros((cap, 2))
        self.nb_rm = np.zeros((2, cap))  # pair constants, recomputed on every kernel entry
        self.nb_i = np.zeros(cap, dtype=np.int32)  # row of each pair, likewise
        # buffers of the serial force pass (see _kernels_contact.compute_forces): room
        # for 4 touching pairs per disk (a jammed packing has about 1.5; more falls back)
        pcap = _record_rows(min(cap, 4 * n + 16))
        self.touching = np.zeros(pcap, dtype=np.int32)
        self.pair_in = np.zeros((_PAIR_IN, pcap))
        self.pair_out = np.zeros((_PAIR_OUT, pcap))
        self.disk_rec = np.zeros((n, _DISK_REC))
        self.pair_perm = np.zeros(cap, dtype=np.int32)  # its order of the pairs
        self.pair_pi = np.zeros(cap, dtype=np.int32)
        self.pair_pj = np.zeros(cap, dtype=np.int32)
        self.pair_meff = np.zeros(cap)
        self.pair_xi = np.zeros((cap, 2))
        self.threads = threads
        self.order = np.zeros(n, dtype=np.int64)
        self.itmp = np.zeros(n, dtype=np.int64)
        self.ftmp = np.zeros(n)
        self.counters = np.zeros(4, dtype=np.int64)
        kind, geom, segs = _wall_arrays(container)
        self.wall_state = np.array([kind, 0], dtype=np.int64)
        self.wall_geom = geom
        self.segs = segs
        self.wc_idx = np.zeros(n, dtype=np.int64)
        self.wc_start = np.zeros(n + 1, dtype=np.int64)
        self.wc_seg = np.zeros(max(4 * n, 16) if kind == _WALL_POLYGON else 1, dtype=np.int64)
        self.fire_state = np.zeros(5)
        self._reset_fire()
        self._make_grid()
        self.forces_valid = False

    # ---------------------------------------------------------------- setup
    @property
    def threads(self) -> int:
        """Number of threads (chunks) of the force loop and integrator.

        1 is the serial path, bit-for-bit reproducible.  T > 1 splits the disks
        into T chunks worked on by numba threads (``numba.set_num_threads``,
        at most ``NUMBA_NUM_THREADS``) without atomics; the sums then run in
        an order fixed by the neighbour list and T, so a run is reproducible
        run to run for the same T, and equal to the serial one to rounding.
        """
        return self._threads

    @threads.setter
    def threads(self, value: int) -> None:
        if int(value) != value or value < 1:
            raise ValueError(f"threads={value!r} is invalid; valid range: integer >= 1")
        self._threads = t = int(value)
        cap = self.nb_j.shape[0] if t > 1 else 1
        self.par_bounds = np.zeros(t + 1, dtype=np.int64)
        self.par_cross_start = np.zeros(t + 1, dtype=np.int64)
        self.par_cross = np.zeros(cap, dtype=np.int64)
        self.par_spill = np.zeros((cap, 4))
        self.par_wc_bounds = np.zeros(t + 1, dtype=np.int64)
        self.par_stat = np.zeros((t, 3), dtype=np.int64)

    def _use_threads(self) -> None:
        if self._threads > 1:
            import numba

            numba.set_num_threads(min(self._threads, numba.config.NUMBA_NUM_THREADS))

    def _update_masses(self) -> None:
        self.mass[:] = self.law.density * math.pi * self.rad**2
        self.inertia[:] = 0.5 * self.mass * self.rad**2

    def _make_grid(self) -> None:
        """Cell grid over the container (or the disks), cells ≥ 2 r_max + skin."""
        h = 1.2 * (2.0 * float(self.rad.max()) + self.numerics.skin)
        if self.container is None:
            lo = self.pos.min(axis=0) - h
            hi = self.pos.max(axis=0) + h
        else:
            b = self.container.bounds()
            lo = np.array(b[:2]) - h
            hi = np.array(b[2:]) + h
        ncx = max(int(math.ceil((hi[0] - lo[0]) / h)), 1)
        ncy = max(int(math.ceil((hi[1] - lo[1]) / h)), 1)
        self.grid = np.array([lo[0], lo[1], h, ncx, ncy], dtype=np.float64)
        self._make_cells()

    def _make_cells(self) -> None:
        ncx, ncy = int(self.grid[3]), int(self.grid[4])
        self.cell_start = np.zeros(ncx * ncy + 1, dtype=np.int64)
        self.cell_rank = _morton_rank(ncx, ncy)
        if self.wall_state[0] == _WALL_POLYGON:
            self._bin_segments()
        else:
            self.seg_cell_start = np.zeros(ncx * ncy + 1, dtype=np.int64)
            self.seg_cell = np.zeros(1, dtype=np.int64)

    def _bin_segments(self) -> None:
        x0, y0, h, ncx, ncy = self.grid
        ncx, ncy = int(ncx), int(ncy)
        cells: list[list[int]] = [[] for _ in range(ncx * ncy)]
        for s, (ax, ay, bx, by) in enumerate(self.segs):
            i0 = int(np.clip((min(ax, bx) - x0) // h, 0, ncx - 1))
            i1 = int(np.clip((max(ax, bx) - x0) // h, 0, ncx - 1))
            j0 = int(np.clip((min(ay, by) - y0) // h, 0, ncy - 1))
            j1 = int(np.clip((max(ay, by) - y0) // h, 0, ncy - 1))
            for j in range(j0, j1 + 1):
                for i in range(i0, i1 + 1):
                    cells[j * ncx + i].append(s)
        counts = np.array([len(c) for c in cells], dtype=np.int64)
        self.seg_cell_start = np.r_[0, np.cumsum(counts)].astype(np.int64)
        flat = [s for c in cells for s in c]
        self.seg_cell = np.array(flat if flat else [0], dtype=np.int64)

    def _reset_fire(self) -> None:
        self.fire_state[:] = (self.dt, 0.25, 0, 0, 0)

    def _tuples(self):
        particles = (self.pos, self.vel, self.omg, self.rad, self.mass, self.inertia, self.frc,
                     self.trq, self.f_ext, self.t_ext, self.ids, self.w_xi, self.x_ref)
        nlist = (self.nb_start, self.nb_j, self.nb_xi, self.old_start, self.old_j, self.old_xi,
                 self.grid, self.cell_rank, self.cell_start, self.order, self.itmp, self.ftmp,
                 self.counters, self.nb_rm, self.par_bounds, self.par_cross_start,
                 self.par_cross, self.par_spill, self.par_wc_bounds, self.par_stat, self.nb_i,
                 self.touching, self.pair_in, self.pair_out, self.disk_rec, self.pair_perm,
                 self.pair_pi, self.pair_pj, self.pair_meff, self.pair_xi)
        wall = (self.wall_state, self.wall_geom, self.wc_idx, self.wc_start, self.wc_seg,
                self.segs, self.seg_cell_start, self.seg_cell)
        return particles, nlist, wall

    # -------------------------------------------------------------- errors
    def _raise(self, status: int, where: str) -> None:
        if status == _NB_OVERFLOW:
            need = int(self.counters[0])
            raise BufferOverflowError(
                f"{where}: neighbour list needs {need} entries but holds {self.nb_j.shape[0]}; "
                f"raise Numerics.neighbors_per_disk (now {self.numerics.neighbors_per_disk}, "
                f"need >= {math.ceil(need / self.n)}) or lower Numerics.skin")
        if status == _WALL_OVERFLOW:
            raise BufferOverflowError(
                f"{where}: wall candidate list needs {int(self.counters[1])} entries but holds "
                f"{self.wc_seg.shape[0]}; refine less or coarsen the outline")
        if status == _BLOWUP:
            raise BlowUpError(
                f"{where}: blow-up detected (overlap or step above "
                f"overlap_limit={self.numerics.overlap_limit} of a radius, or non-finite "
                f"state): dt={self.dt:.3g} s is too large for kn={self.law.kn:.3g}; valid "
                f"range roughly dt <= ContactLaw.stable_timestep(r_min, delta_max)")
        if status == _STALLED:
            raise ConvergenceError(f"{where}: FIRE made no progress for "
                                   f"{FireParams().n_neg_max} steps")
        if status not in (_OK, _CONVERGED):
            raise DemError(f"{where}: kernel status {status}")

    # ------------------------------------------------------------ dynamics
    def refresh(self) -> None:
        """Rebuild lists and evaluate forces (history not advanced)."""
        k = kernels()
        for _ in range(3):
            st = k.refresh(*self._tuples(), self.law_array, self.numerics.skin)
            if st != _GRID:
                break
            self._make_grid()
        self._raise(st, "refresh")
        self.forces_valid = True

    def _call(self, fn, *args):
        """Run a stepping kernel, regridding when the disks outgrew the cells."""
        self._use_threads()
        while True:
            st, steps = fn(*self._tuples(), self.law_array, self.numerics.skin, *args)
            if st != _GRID:
                return st, steps
            self._make_grid()
            self.refresh()

    def run(self, nsteps: int, drag: float = 0.0) -> None:
        """Velocity-Verlet MD for ``nsteps`` steps of ``dt``.

        ``drag`` (1/s, ≥ 0) adds a global viscous damping (velocities decay as
        e^{−drag·t}); 0 is plain NVE with the contact law's own dissipation.
        """
        if not drag >= 0:
            raise ValueError(f"drag={drag!r} is invalid; valid range: >= 0 (1/s)")
        if not self.forces_valid:
            self.refresh()
        done = 0
        while done < nsteps:
            st, steps = self._call(kernels().run_md, int(nsteps - done), float(drag))
            done += steps
            self._raise(st, f"MD step {done}")

    def relax(self, fire: FireParams = _FIRE, max_steps: int | None = None,
              chunk: int = 2000, callback: Callable[[int, float, float], None] | None = None,
              reset: bool = True) -> FireResult:
        """FIRE to every |F_i| < ftol and |τ_i| < ttol, or ``max_steps``.

        ``callback(steps, max_force, max_torque)`` is called after every
        ``chunk`` steps (progress display, checkpoints).  The result says
        whether the tolerance was reached; it is never silently assumed.
        """
        k = kernels()
        if reset:
            self._reset_fire()
            self.fire_state[1] = fire.alpha0
        fp = np.array([fire.dt_max * self.dt, fire.dt_min * self.dt, fire.n_delay, fire.f_inc,
                       fire.f_dec, fire.alpha0, fire.f_alpha, fire.n_neg_max], dtype=np.float64)
        limit = fire.max_steps if max_steps is None else max_steps
        saved = self.law_array
        if not fire.contact_damping:
            self.law_array = saved.copy()
            self.law_array[2] = 0.0
        # a new relaxation starts from forces of the law it minimises; a resumed
        # one continues from the checkpointed forces, so that it is bit-for-bit
        if reset or not self.forces_valid:
            self.refresh()
        try:
            return self._relax(k, fire, fp, limit, chunk, callback)
        finally:
            if not fire.contact_damping:
                self.law_array = saved
                self.forces_valid = False

    def _relax(self, k, fire, fp, limit, chunk, callback) -> FireResult:
        done = 0
        converged = False
        while done < limit:
            st, steps = self._call(k.run_fire, fp, self.fire_state, fire.ftol, fire.ttol,
                                   int(min(chunk, limit - done)))
            done += steps
            if st == _CONVERGED:
                converged = True
                break
            self._raise(st, f"FIRE step {done}")
            if callback is not None:
                fm, tm = k.residuals(self.frc, self.trq)
                callback(done, float(fm), float(tm))
        fm, tm = k.residuals(self.frc, self.trq)
        return FireResult(converged, done, float(fm), float(tm), fire.ftol, fire.ttol)

    # ------------------------------------------------------------ mutation
    def set_radii(self, radii) -> None:
        """Set radii (original order); masses follow the areal density."""
        r = np.asarray(radii, dtype=np.float64)
        if r.shape != (self.n,) or not np.all(r > 0):
            raise ValueError("radii must have shape (N,) and be > 0")
        self.rad[:] = r[self.ids]
        self._update_masses()
        self.forces_valid = False

    def scale_radii(self, factor: float) -> None:
        """Multiply every radius by ``factor`` > 0."""
        if not factor > 0:
            raise ValueError(f"factor={factor!r} is invalid; valid range: > 0")
        self.rad *= factor
        self._update_masses()
        self.forces_valid = False

    def set_external(self, force=None, torque=None) -> None:
        """Constant external loads (original order): force (N, 2) in N, torque (N,) in N·m."""
        if force is not None:
            self.f_ext[:] = np.asarray(force, dtype=np.float64)[self.ids]
        if torque is not None:
            self.t_ext[:] = np.asarray(torque, dtype=np.float64)[self.ids]
        self.forces_valid = False

    def set_velocities(self, velocities=None, omegas=None) -> None:
        """Set v (N, 2) and ω (N,) in original order."""
        if velocities is not None:
            self.vel[:] = np.asarray(velocities, dtype=np.float64)[self.ids]
        if omegas is not None:
            self.omg[:] = np.asarray(omegas, dtype=np.float64)[self.ids]
        self.forces_valid = False

    # ------------------------------------------------------------- queries
    def _original(self, a: np.ndarray) -> np.ndarray:
        out = np.empty_like(a)
        out[self.ids] = a
        return out

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) centres, original order (a copy)."""
        return self._original(self.pos)

    @property
    def radii(self) -> np.ndarray:
        """(N,) radii, original order."""
        return self._original(self.rad)

    @property
    def velocities(self) -> np.ndarray:
        """(N, 2) velocities, original order."""
        return self._original(self.vel)

    @property
    def omegas(self) -> np.ndarray:
        """(N,) angular velocities, original order."""
        return self._original(self.omg)

    @property
    def forces(self) -> np.ndarray:
        """(N, 2) total forces of the last evaluation, original order."""
        return self._original(self.frc)

    @property
    def torques(self) -> np.ndarray:
        """(N,) total torques of the last evaluation, original order."""
        return self._original(self.trq)

    @property
    def masses(self) -> np.ndarray:
        """(N,) masses, original order."""
        return self._original(self.mass)

    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy, J."""
        return float(np.sum(0.5 * self.mass * np.sum(self.vel**2, axis=1))
                     + np.sum(0.5 * self.inertia * self.omg**2))

    def pair_histories(self) -> dict[tuple[int, int], np.ndarray]:
        """{(i, j): ξ (2,)} for listed pairs with non-zero history, i < j original."""
        out = {}
        for a in range(self.n):
            for k in range(self.nb_start[a], self.nb_start[a + 1]):
                b = int(self.nb_j[k])
                xi = self.nb_xi[k]
                if xi[0] != 0.0 or xi[1] != 0.0:
                    i, j = int(self.ids[a]), int(self.ids[b])
                    out[(i, j) if i < j else (j, i)] = xi.copy() if i < j else -xi
        return out

    def contacts(self) -> ContactNetwork:
        """Contact network, pressures and elastic energy at the current state."""
        if not self.forces_valid:
            self.refresh()
        k = kernels()
        cap = self.nb_j.shape[0]
        z = np.zeros(self.n, dtype=np.int64)
        pairs = np.zeros((cap, 2), dtype=np.int64)
        pf = np.zeros((cap, 4))
        wid = np.zeros(self.n, dtype=np.int64)
        wf = np.zeros((self.n, 4))
        particles, nlist, wall = self._tuples()
        m, nw, vir, virw, fsum, ratio, energy = k.contact_stats(
            particles, nlist, wall, self.law_array, z, pairs, pf, wid, wf)
        if self.container is None:
            area, perim = math.inf, math.inf
        else:
            area, perim = self.container.area, self.container.perimeter
        return ContactNetwork(
            pairs=self.ids[pairs[:m]], pair_forces=pf[:m].copy(),
            wall_disks=self.ids[wid[:nw]], wall_forces=wf[:nw].copy(),
            coordination=self._original(z),
            pressure_virial=float((vir + virw) / (2.0 * area)),
            pressure_wall=float(fsum / perim),
            mean_overlap_ratio=float(ratio / m) if m else 0.0,
            elastic_energy=float(energy))

    # --------------------------------------------------------- checkpoints
    _STATE = ("pos", "vel", "omg", "rad", "mass", "inertia", "frc", "trq", "f_ext", "t_ext",
              "ids", "w_xi", "x_ref", "nb_start", "nb_j", "nb_xi", "grid", "counters",
              "wall_state", "wc_idx", "wc_start", "wc_seg", "fire_state")

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Every array needed to continue bit-for-bit (internal order)."""
        d = {name: getattr(self, name).copy() for name in self._STATE}
        d["forces_valid"] = np.array(self.forces_valid)
        return d

    def load_state_arrays(self, d: dict[str, np.ndarray]) -> None:
        """Inverse of :meth:`state_arrays` (same N, container, law, numerics)."""
        for name in self._STATE:
            src = np.asarray(d[name])
            dst = getattr(self, name)
            if src.shape != dst.shape:
                if name in ("grid",):
                    setattr(self, name, src.copy())
                    continue
                raise ValueError(f"checkpoint array {name} has shape {src.shape}, "
                                 f"expected {dst.shape}")
            dst[...] = src
        # the grid may have been regridded before the checkpoint
        ncx, ncy = int(self.grid[3]), int(self.grid[4])
        self._make_cells()
        if self.wall_state[0] == _WALL_POLYGON:
            self._bin_segments()
        else:
            self.seg_cell_start = np.zeros(ncx * ncy + 1, dtype=np.int64)
        self.forces_valid = bool(d["forces_valid"])
