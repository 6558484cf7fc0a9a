"""Inflating the large disk nearest the centre and relaxing (the paper's experiment)."""

from __future__ import annotations

import os

import numpy as np

from screenfem.dem.progress import Progress
from screenfem.dem.protocol import _Driver, _load, system_from
from screenfem.dem.results import CompressionResult, InflationResult

__all__ = ["inflate_center"]


def inflate_center(compressed: CompressionResult, d0: float | None = None, *,
                   deflate: bool | None = None, skip_rattlers: bool = True,
                   checkpoint: str | os.PathLike | None = None,
                   resume: bool = False, checkpoint_every: float = 60.0,
                   progress: Progress | None = None) -> InflationResult:
    """Inflate the large disk nearest the container centre, relax, record displacements.

    Parameters
    ----------
    compressed
        Output of :func:`compress` (its state carries the contact histories).
    d0
        Radius increment in length units (default ``params.d0_fraction`` × r_in;
        negative deflates).
    deflate
        Also shrink it back to r_in and relax (default ``params.deflate``).
    skip_rattlers
        Choose the nearest large disk that is not a rattler (the paper's
        choice is the nearest large disk; a rattler there would not respond).

    Raises
    ------
    ConvergenceError
        If a relaxation does not converge.
    """
    params = compressed.params
    deflate = params.deflate if deflate is None else deflate
    packing = compressed.packing
    system = system_from(packing, params)
    progress = Progress() if progress is None else progress
    radii = system.radii
    container = packing.container
    center = np.array(container.center)
    large = radii > 0.5 * (radii.min() + radii.max()) if radii.max() > radii.min() else \
        np.ones(system.n, dtype=bool)
    if skip_rattlers and np.any(large & ~compressed.rattlers):
        # a rattler carries no force: inflating it probes nothing until it touches
        large &= ~compressed.rattlers
    dist = np.linalg.norm(system.positions - center, axis=1)
    k = int(np.flatnonzero(large)[np.argmin(dist[large])])
    r_in = float(radii[k])
    d0 = params.d0_fraction * r_in if d0 is None else float(d0)
    if not (-r_in < d0):
        raise ValueError(f"d0={d0!r} is invalid; valid range: d0 > -r_in = {-r_in}")
    before = system.positions
    net0 = system.contacts()
    st = _load(checkpoint, resume, system, params, "inflate") or {
        "kind": "inflate", "stage": "inflate", "fire_steps": 0, "p": None, "after": None}
    drv = _Driver(system, params, st, checkpoint, checkpoint_every, progress)
    after = deflated = None
    net1 = None
    def ramp(stage: str, r_from: float, r_to: float) -> None:
        # quasi-static: the radius moves in small increments of strongly damped MD, so
        # the work of the inflation is dissipated as it is done instead of fluidising a
        # packing whose elastic energy is far smaller; then FIRE.
        inc = params.inflation_increments
        while not st.get("ramped") and st.get("inc", 0) < inc:
            r = radii.copy()
            r[k] = r_from + (r_to - r_from) * (st.get("inc", 0) + 1) / inc
            system.set_radii(r)
            if params.inflation_relax:
                drv.relax(stage)
            else:
                # viscous drag with a decay time of ramp_drag_steps steps
                system.run(params.ramp_steps, drag=1.0 / (params.ramp_drag_steps * system.dt))
                st["md_steps"] = st.get("md_steps", 0) + params.ramp_steps
            st["inc"] = st.get("inc", 0) + 1
            drv.progress.update(stage, None, params.pressure, 0.0, st["fire_steps"])
            drv.maybe_save()
        st["ramped"] = True
        st["inc"] = 0
        drv.relax(stage)
        st["ramped"] = False

    try:
        if st["stage"] == "inflate":
            ramp("inflate", r_in, r_in + d0)
            st["stage"] = "deflate" if deflate else "done"
            st["after"] = system.positions.tolist()
            net1 = system.contacts()
            st["p_after"] = net1.pressure_virial / params.law.kn
            drv.save()
        after = np.array(st["after"])
        if st["stage"] == "deflate":
            ramp("deflate", r_in + d0, r_in)
            st["stage"] = "done"
            drv.save()
        if deflate:
            deflated = system.positions
    finally:
        drv.progress.close()
    if net1 is None and not deflate:
        net1 = system.contacts()
    return InflationResult(
        positions_before=before, positions_after=after, radii=radii, inflated=k, r_in=r_in,
        r_out=float(container.mean_radius), d0=d0, center=center,
        rattlers=compressed.rattlers.copy(), pressure=compressed.pressure, params=params,
        outline=container.outline(), contacts_before=net0, contacts_after=net1,
        pressure_after=float(st["p_after"]), positions_deflated=deflated,
        fire_steps=int(st["fire_steps"]), md_steps=int(st.get("md_steps", 0)))
