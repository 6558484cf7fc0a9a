"""The paper's protocol: compress to a target P̃ = P/k_n, inflate one disk, relax.

A run is a small state machine (stage + a few scalars) on top of a
:class:`~screenfem.dem.system.DiskSystem`; both are written to an atomic
checkpoint at most every ``checkpoint_every`` seconds, between FIRE chunks, so
a resumed run continues bit for bit.
"""
from __future__ import annotations

import dataclasses
import enum
import math
import os
import time
from dataclasses import dataclass


from screenfem.dem.checkpoint import load_checkpoint, save_checkpoint
from screenfem.dem.errors import ConvergenceError
from screenfem.dem.packing import Packing
from screenfem.dem.params import ContactLaw, FireParams, Numerics
from screenfem.dem.progress import Progress
from screenfem.dem.results import CompressionResult, find_rattlers
from screenfem.dem.system import DiskSystem, FireResult

__all__ = ["CompressionMethod", "ProtocolParams", "compress", "params_to_dict", "system_from"]

#: Smallest container radius, in large-disk radii, that leaves room for a profile.
MIN_CONTAINER_RATIO = 5.0


class CompressionMethod(enum.Enum):
    """How :func:`compress` reaches the target pressure.

    ``HERTZ_SCALING``: grow all disks past jamming to
    ``overshoot`` × target, then run FIRE continuously while rescaling all
    radii every ``control_steps`` with the Hertz law (P ∝ δ^{3/2}), until the
    forces are relaxed and P̃ is within ``pressure_tol`` — approaching from
    above.
    ``PAPER``: inflate every disk by ``paper_factor`` (1.00004), relax to the
    force tolerance, repeat until P̃ reaches the target (very slow below
    jamming).  One step adds 4e-5 to every overlap ratio, about the mean
    overlap itself at P̃ = 2e-7, so the step that crosses the target can
    overshoot it by ~100 %; P̃ is then brought within ``pressure_tol`` by the
    same small Hertz-law radius corrections as ``HERTZ_SCALING`` (from above).
    ``FRICTIONLESS``: ``HERTZ_SCALING`` with the friction coefficient set to
    zero, then friction switched on (tangential springs from zero, so the
    frictionless equilibrium is also a frictional one), a FIRE relaxation and,
    if P̃ drifted out of tolerance, the same Hertz-law control with friction.
    Frictionless disks cannot stop at a loose, friction-stabilised density:
    they jam near random close packing (φ ≈ 0.83 at N = 1000, against 0.78
    for frictional compression, with z ≈ 3.9 instead of 3.1), which is the
    regime of the paper's experiment (φ ≈ 0.84). The default: its packings
    respond linearly up to a few mean overlaps, while the loose frictional
    packings of the other two methods rearrange under an eighth of one
    (``examples/preparation_study.py``).
    """

    HERTZ_SCALING = "hertz-scaling"
    PAPER = "paper"
    FRICTIONLESS = "frictionless"


@dataclass(frozen=True)
class ProtocolParams:
    """Every parameter of a protocol run (defaults: the paper's anomalous case).

    Parameters
    ----------
    pressure
        Target P̃ = P/k_n (paper: 2e-7 anomalous, 2.25e-6 quasi-elastic).
    pressure_tol
        Relative tolerance on P̃ (0.02).
    method
        :class:`CompressionMethod`.
    packing_fraction
        Area fraction of the random initial packing (0.45).
    paper_factor
        Radius inflation per cycle of the paper's method (1.00004).
    overshoot
        Hertz scaling: first stop growing at this multiple of the target.
    growth
        Hertz scaling: relative radius growth per growth chunk below jamming.
    growth_steps
        FIRE steps after each growth increment.
    control_steps
        Hertz scaling: FIRE steps between radius corrections of the pressure
        control above jamming.
    max_cycles
        Paper method: maximum inflate–relax cycles.
    d0_fraction
        Radius increment of the inflated disk as a fraction of its radius (the
        paper's is 0.1); used when ``d0_overlaps`` is None.
    d0_overlaps
        Radius increment as a multiple of the packing's mean overlap δ̄
        (:attr:`CompressionResult.mean_overlap`; default 1, inside the linear
        regime); takes precedence over ``d0_fraction`` unless None.
    deflate
        Also deflate it back and relax (tests plasticity).
    inflation_increments, ramp_steps, ramp_drag_steps
        The radius change is applied in this many equal increments, each
        followed by ``ramp_steps`` MD steps with a global viscous drag of
        decay time ``ramp_drag_steps`` steps; then FIRE relaxes to the
        tolerance.  Even 1 % of a radius is ~100 mean overlaps at P̃ = 2e-7:
        applied at once (or in 100 steps of undamped-enough MD) its work, more
        than the whole packing's elastic energy, fluidised and unjammed 1000-
        and 16000-disk packings.
    inflation_relax
        Relax every increment to the force tolerance with FIRE instead of
        ``ramp_steps`` of damped MD (quasi-static in the strict sense, and
        slower); the final FIRE relaxation follows either way.
    law, fire, numerics
        Contact law, FIRE and numerical parameters; ``numerics.dt=None`` is
        resolved to :meth:`ContactLaw.stable_timestep` for the largest
        overlap expected at ``overshoot`` × target.
    """

    pressure: float = 2e-7
    pressure_tol: float = 0.02
    method: CompressionMethod = CompressionMethod.FRICTIONLESS
    packing_fraction: float = 0.45
    paper_factor: float = 1.00004
    overshoot: float = 4.0
    growth: float = 1e-3
    growth_steps: int = 200
    control_steps: int = 500
    max_cycles: int = 1_000_000
    d0_fraction: float = 0.1
    d0_overlaps: float | None = 1.0
    deflate: bool = True
    inflation_increments: int = 1000
    ramp_steps: int = 20
    ramp_drag_steps: float = 50.0
    inflation_relax: bool = False
    law: ContactLaw = ContactLaw()
    fire: FireParams = FireParams()
    numerics: Numerics = Numerics()

    def __post_init__(self) -> None:
        def bad(name, valid):
            raise ValueError(f"{name}={getattr(self, name)!r} is invalid; valid range: {valid}")
        if not (0 < self.pressure < 1):
            bad("pressure", "0 < P~ < 1 (dimensionless P/k_n)")
        if not (0 < self.pressure_tol < 1):
            bad("pressure_tol", "0 < tol < 1")
        if not isinstance(self.method, CompressionMethod):
            bad("method", "a CompressionMethod")
        if not (0 < self.packing_fraction <= 0.5):
            bad("packing_fraction", "(0, 0.5]")
        if not (1 < self.paper_factor < 1.1):
            bad("paper_factor", "1 < factor < 1.1")
        if not self.overshoot > 1:
            bad("overshoot", "> 1")
        if not (0 < self.growth < 0.05):
            bad("growth", "0 < growth < 0.05")
        if not (-1 < self.d0_fraction < 1):
            bad("d0_fraction", "-1 < d0_fraction < 1")
        if self.d0_overlaps is not None and not (
                math.isfinite(self.d0_overlaps) and self.d0_overlaps != 0):
            bad("d0_overlaps", "a finite non-zero multiple of the mean overlap (or None)")
        if not (isinstance(self.inflation_increments, int) and self.inflation_increments >= 1):
            bad("inflation_increments", "integer >= 1")
        if not (isinstance(self.ramp_steps, int) and self.ramp_steps >= 0):
            bad("ramp_steps", "integer >= 0")
        if not self.ramp_drag_steps > 0:
            bad("ramp_drag_steps", "> 0 (steps)")
        if not isinstance(self.inflation_relax, bool):
            bad("inflation_relax", "True or False")

    def resolved(self, r_min: float) -> ProtocolParams:
        """Copy with ``numerics.dt`` set (unchanged if already set)."""
        if self.numerics.dt is not None:
            return self
        return dataclasses.replace(self, numerics=dataclasses.replace(
            self.numerics, dt=self.law.stable_timestep(r_min, self.delta_max(r_min))))

    def delta_max(self, r: float) -> float:
        """Largest overlap expected: 10 × the mean overlap at overshoot × target.

        Mean contact force f = 2π P r̄ /(φ_J z) with φ_J = 0.84, z = 4 and
        r̄ = 1.2 r, inverted through f = k_n √(r̄/2) δ^{3/2}.
        """
        rbar = 1.2 * r
        p = self.overshoot * self.pressure * self.law.kn
        f = 2.0 * math.pi * p * rbar / (0.84 * 4.0)
        return 10.0 * (f / (self.law.kn * math.sqrt(rbar / 2.0))) ** (2.0 / 3.0)


def params_to_dict(p: ProtocolParams) -> dict:
    """JSON-serialisable dict of the parameters."""
    d = dataclasses.asdict(p)
    d["method"] = p.method.value
    return d


def system_from(packing: Packing, params: ProtocolParams,
                law: ContactLaw | None = None) -> DiskSystem:
    """A :class:`DiskSystem` for ``packing``, restoring its state if it has one.

    ``law`` overrides ``params.law`` (the frictionless stage of
    :attr:`CompressionMethod.FRICTIONLESS`).
    """
    s = DiskSystem(packing.positions, packing.radii, packing.container,
                   params.law if law is None else law, params.numerics,
                   threads=params.numerics.threads)
    if packing.state is not None:
        s.load_state_arrays(packing.state)
    return s


def _min_contacts(law: ContactLaw) -> int:
    # frictionless disks need d + 1 = 3 contacts to be stable; frictional ones 2
    return 3 if law.mu == 0 else 2


class _Driver:
    """Checkpointing, progress and the FIRE calls shared by the protocol stages."""

    def __init__(self, system: DiskSystem, params: ProtocolParams, st: dict,
                 checkpoint: str | os.PathLike | None, every: float, progress: Progress,
                 seed: int | None = None):
        self.system = system
        self.seed = seed
        self.params = params
        self.st = st
        self.path = checkpoint
        self.every = every
        self.progress = progress
        self._last = time.monotonic()

    def save(self) -> None:
        if self.path is not None:
            save_checkpoint(self.path, self.system.state_arrays(),
                            {"protocol": self.st, "params": params_to_dict(self.params),
                             "n": self.system.n, "seed": self.seed})
            self._last = time.monotonic()

    def maybe_save(self) -> None:
        if self.path is not None and time.monotonic() - self._last >= self.every:
            self.save()

    def pressure(self) -> float:
        return self.system.contacts().pressure_virial / self.params.law.kn

    def relax(self, stage: str, max_steps: int | None = None, require: bool = True,
              fresh: bool = True) -> FireResult:
        """FIRE with progress and checkpoints; resumable through ``st['relax_done']``.

        ``fresh=False`` continues the FIRE state (dt, α) of the previous call.
        """
        st = self.st
        fire = self.params.fire
        limit = fire.max_steps if max_steps is None else max_steps
        resume = st.get("relaxing", False)
        before = st.get("relax_done", 0) if resume else 0

        def cb(steps, fmax, tmax):
            st["relaxing"] = True
            st["relax_done"] = before + steps
            st["fire_steps"] = st.get("fire_steps_base", 0) + before + steps
            self.progress.update(stage, st.get("p"), self.params.pressure, fmax,
                                 st["fire_steps"])
            self.maybe_save()

        if not resume:
            st["fire_steps_base"] = st.get("fire_steps", 0)
        res = self.system.relax(fire, max_steps=limit - before, callback=cb,
                                reset=fresh and not resume)
        st["relaxing"] = False
        st["relax_done"] = 0
        st["fire_steps"] = st.get("fire_steps_base", 0) + before + res.steps
        if require and not res.converged:
            raise ConvergenceError(
                f"{stage}: FIRE did not reach max|F| < {fire.ftol:g} N, max|tau| < "
                f"{fire.ttol:g} N m within {limit} steps (max|F| = {res.max_force:.3g}, "
                f"max|tau| = {res.max_torque:.3g}); raise FireParams.max_steps")
        return res


def _read_checkpoint(checkpoint, resume: bool, params: ProtocolParams, n: int, kind: str,
                     seed: int | None = None):
    """(arrays, protocol state) of a checkpoint to continue, or None."""
    if checkpoint is None or not resume or not os.path.exists(checkpoint):
        return None
    arrays, meta = load_checkpoint(checkpoint)
    if meta.get("seed") != seed:
        raise ValueError(f"checkpoint {checkpoint} belongs to seed {meta.get('seed')}, not "
                         f"seed {seed}; delete it or pass the same seed")
    if meta["n"] != n:
        raise ValueError(f"checkpoint {checkpoint} holds n={meta['n']} disks, not n={n}")
    if meta["params"] != params_to_dict(params) or meta["n"] != n:
        raise ValueError(f"checkpoint {checkpoint} was written with other parameters; "
                         f"delete it or pass the same parameters")
    if meta["protocol"].get("kind") != kind:
        raise ValueError(f"checkpoint {checkpoint} belongs to a {meta['protocol'].get('kind')} "
                         f"run, not {kind}")
    return arrays, meta["protocol"]


def _load(checkpoint, resume: bool, system: DiskSystem, params: ProtocolParams, kind: str,
          seed: int | None = None):
    got = _read_checkpoint(checkpoint, resume, params, system.n, kind, seed)
    if got is None:
        return None
    system.load_state_arrays(got[0])
    return got[1]


def _stage_law(params: ProtocolParams, st: dict) -> ContactLaw:
    """The contact law of the current stage: frictionless until friction is switched on."""
    if params.method is CompressionMethod.FRICTIONLESS and not st.get("friction_on"):
        return dataclasses.replace(params.law, mu=0.0)
    return params.law


def compress(packing: Packing, params: ProtocolParams = ProtocolParams(), *,
             checkpoint: str | os.PathLike | None = None, resume: bool = False,
             checkpoint_every: float = 60.0, progress: Progress | None = None
             ) -> CompressionResult:
    """Compress ``packing`` to the target P̃ = P/k_n and relax it to equilibrium.

    Parameters
    ----------
    packing
        Initial disks (e.g. :func:`random_packing`).
    params
        :class:`ProtocolParams`; ``params.method`` chooses the protocol.
    checkpoint
        Path of an atomic checkpoint file, written every ``checkpoint_every``
        seconds; with ``resume`` an existing one is continued exactly.
    progress
        A :class:`Progress` (default: draws on a TTY stderr only).

    Raises
    ------
    ConvergenceError
        If a relaxation or the pressure search does not converge.
    """
    t0 = time.monotonic()
    params = params.resolved(float(packing.radii.min()))
    _check_size(packing)
    progress = Progress() if progress is None else progress
    got = _read_checkpoint(checkpoint, resume, params, packing.n, "compress", packing.seed)
    st = got[1] if got is not None else {
        "kind": "compress", "stage": "paper" if params.method is CompressionMethod.PAPER
        else "grow", "scale": 1.0, "g": params.growth, "iter": 0, "fire_steps": 0,
        "p": None}
    system = system_from(packing, params, _stage_law(params, st))
    if got is not None:
        system.load_state_arrays(got[0])
    drv = _Driver(system, params, st, checkpoint, checkpoint_every, progress, packing.seed)
    target = params.pressure
    tol = params.pressure_tol
    res = None
    try:
        while st["stage"] != "done":
            if st["stage"] == "grow":
                _grow_step(drv, system, params)
            elif st["stage"] == "barostat":
                res = _barostat_step(drv, system, params)
                if st["stage"] == "done" and not st.get("friction_on") and \
                        params.method is CompressionMethod.FRICTIONLESS:
                    st["stage"] = "friction"
            elif st["stage"] == "friction":
                # friction on: a fresh frictional system from the frictionless equilibrium
                # (zero tangential springs), relaxed; the pressure control continues with
                # friction if P~ moved out of tolerance
                if not st.get("friction_on"):
                    system = DiskSystem(system.positions, system.radii, packing.container,
                                        params.law, params.numerics,
                                        threads=params.numerics.threads)
                    drv.system = system
                    st["friction_on"] = True
                    st["baro_started"] = False
                res = drv.relax("friction")
                st["p"] = drv.pressure()
                st["stage"] = ("done" if abs(st["p"] / target - 1.0) <= tol else "barostat")
            elif st["stage"] == "paper":
                if not st.get("relaxing"):
                    system.scale_radii(params.paper_factor)
                    st["scale"] *= params.paper_factor
                    st["iter"] += 1
                res = drv.relax("paper")
                p = drv.pressure()
                st["p"] = p
                if p > target * (1.0 + tol):
                    st["stage"] = "barostat"  # overshot by the last step: land from above
                elif p >= target * (1.0 - tol):
                    st["stage"] = "done"
                elif st["iter"] >= params.max_cycles:
                    raise ConvergenceError(
                        f"paper protocol: P~={p:.3g} < target {target:.3g} after "
                        f"{st['iter']} cycles; raise ProtocolParams.max_cycles")
            drv.progress.update(st["stage"], st["p"], target, 0.0, st["fire_steps"], True)
            drv.maybe_save()
    finally:
        drv.progress.close()
    drv.save()
    if res is None:
        res = drv.relax("final")
    net = system.contacts()
    state = system.state_arrays()
    out = Packing(system.positions, system.radii, packing.container, packing.seed, state)
    return CompressionResult(
        packing=out, pressure=net.pressure_virial / params.law.kn,
        pressure_wall=net.pressure_wall / params.law.kn, method=params.method,
        iterations=int(st["iter"]), fire_steps=int(st["fire_steps"]),
        wall_time=time.monotonic() - t0, relaxation=res, contacts=net,
        rattlers=find_rattlers(net, system.n, _min_contacts(params.law)), params=params)


def _check_size(packing: Packing) -> None:
    """Refuse packings too small to give a radial profile (r_out/r_in < 5)."""
    ratio = packing.container.mean_radius / float(packing.radii.max())
    if ratio < MIN_CONTAINER_RATIO:
        raise ValueError(
            f"n={packing.n} is too small: the container radius is {ratio:.2f} large-disk radii "
            f"(need >= {MIN_CONTAINER_RATIO:g} for a radial profile outside the inflated disk; "
            f"about n >= 40 at packing_fraction 0.45)")


def _grow_step(drv: _Driver, system: DiskSystem, params: ProtocolParams) -> None:
    """Below jamming: grow every disk by g, a few FIRE steps, measure P̃."""
    st = drv.st
    g = st["g"]
    if not st.get("relaxing"):  # a resumed relaxation was already grown
        system.scale_radii(1.0 + g)
        st["scale"] *= 1.0 + g
    drv.relax("grow", max_steps=params.growth_steps, require=False)
    net = system.contacts()
    p = net.pressure_virial / params.law.kn
    st["p"] = p
    p_hi = params.overshoot * params.pressure
    if p > p_hi:
        st["stage"] = "barostat"
    elif p > 0:
        # Hertz: P ∝ δ^{3/2}, so the growth still needed is m·((P_hi/P)^{2/3} − 1)
        need = net.mean_overlap_ratio * ((p_hi / p) ** (2.0 / 3.0) - 1.0)
        st["g"] = float(min(params.growth, max(1.2 * need, 0.01 * params.growth)))


def _barostat_step(drv: _Driver, system: DiskSystem, params: ProtocolParams) -> FireResult:
    """Above jamming: ``control_steps`` of continuing FIRE, then rescale all radii.

    Hertz: P^{2/3} ∝ mean overlap, and an affine radius change ds/s adds ds/s
    to the mean overlap ratio m, so the target needs ds/s = m((P_t/P)^{2/3} − 1);
    a gain of 1/2 on the in-flight pressure, and a cap of one target overlap
    ratio per chunk, keep this feedback from overshooting the (very sharp, and
    history-dependent) jamming point.  Relaxing fully between rescalings
    instead thrashes near jamming at N = 16000: every shrink unjammed the
    packing and every regrowth overshot.  Done when FIRE converged inside
    the chunk and P̃ is within tolerance.
    """
    st = drv.st
    target = params.pressure
    res = drv.relax("barostat", max_steps=params.control_steps, require=False,
                    fresh=not st.get("baro_started", False))
    st["baro_started"] = True
    st["baro_steps"] = st.get("baro_steps", 0) + res.steps
    net = system.contacts()
    p = net.pressure_virial / params.law.kn
    m = net.mean_overlap_ratio
    st["p"] = p
    if res.converged and abs(p / target - 1.0) <= params.pressure_tol:
        st["stage"] = "done"
        return res
    if st["baro_steps"] >= params.fire.max_steps:
        raise ConvergenceError(
            f"pressure control: P~={p:.4g} not within {params.pressure_tol:g} of {target:.4g} "
            f"with forces relaxed after {st['baro_steps']} FIRE steps; raise "
            f"FireParams.max_steps")
    if abs(p / target - 1.0) <= params.pressure_tol:
        # on target: let FIRE finish instead of perturbing it again
        return res
    r = float(system.rad.min())
    # mean overlap ratio expected at the target (Hertz estimate of delta_max / 10)
    m_target = params.delta_max(r) / 10.0 / (2.4 * r) / params.overshoot ** (2.0 / 3.0)
    if p > 1e-3 * target and m > 0:
        step = 0.5 * m * ((target / p) ** (2.0 / 3.0) - 1.0)
    else:
        step = 0.1 * m_target
    # far below the target the packing is (nearly) unjammed: larger growth is safe
    cap = m_target if p > 0.05 * target else 10.0 * m_target
    step = float(min(max(step, -m_target), cap))
    system.scale_radii(1.0 + step)
    st["scale"] *= 1.0 + step
    st["iter"] += 1
    return res
