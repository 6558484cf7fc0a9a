"""Result records of the protocol (frozen dataclasses) and rattler detection."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from screenfem.dem.packing import Packing
from screenfem.dem.system import ContactNetwork, FireResult

if TYPE_CHECKING:
    from screenfem.dem.protocol import CompressionMethod, ProtocolParams

__all__ = ["CompressionResult", "InflationResult", "find_rattlers"]


def find_rattlers(net: ContactNetwork, n: int, min_contacts: int) -> np.ndarray:
    """Disks with fewer than ``min_contacts`` contacts among non-rattlers, iteratively.

    Walls count as contacts.  Returns a bool mask (N,).
    """
    rattler = np.zeros(n, dtype=bool)
    wall_z = np.bincount(net.wall_disks, minlength=n)
    while True:
        live = ~rattler[net.pairs[:, 0]] & ~rattler[net.pairs[:, 1]]
        z = wall_z + np.bincount(net.pairs[live].ravel(), minlength=n)
        new = ~rattler & (z < min_contacts)
        if not new.any():
            return rattler
        rattler |= new


@dataclass(frozen=True)
class CompressionResult:
    """A mechanically stable packing at the target pressure.

    ``pressure`` is the virial P̃ = P/k_n, ``pressure_wall`` the wall P̃;
    ``method`` records which protocol made it; ``params`` has the resolved
    time step; ``packing.state`` lets :func:`inflate_center` continue exactly.
    """

    packing: Packing
    pressure: float
    pressure_wall: float
    method: CompressionMethod
    iterations: int
    fire_steps: int
    wall_time: float
    relaxation: FireResult
    contacts: ContactNetwork = field(repr=False)
    rattlers: np.ndarray = field(repr=False)
    params: ProtocolParams = field(repr=False)


@dataclass(frozen=True)
class InflationResult:
    """Response of the packing to inflating the large disk nearest the centre.

    Attributes
    ----------
    positions_before, positions_after : (N, 2)
        Equilibrium centres before and after inflation (length units).
    radii : (N,)
        Radii before inflation.
    inflated : int
        Index of the inflated disk.
    r_in : float
        Its radius before inflation.
    r_out : float
        Container radius (mean radius for a non-circular container).
    d0 : float
        Radius increment (length units).
    center : (2,)
        Container centre.
    rattlers : (N,) bool
        Rattlers of the state before inflation.
    pressure : float
        P̃ before inflation (virial).
    params : ProtocolParams
        Protocol parameters (resolved dt).
    outline : (M, 2)
        Container outline.
    contacts_before, contacts_after : ContactNetwork
        Contact networks of both states.
    pressure_after : float
        P̃ after inflation.
    positions_deflated : (N, 2) or None
        Centres after deflating back to ``r_in`` and relaxing.
    """

    positions_before: np.ndarray
    positions_after: np.ndarray
    radii: np.ndarray
    inflated: int
    r_in: float
    r_out: float
    d0: float
    center: np.ndarray
    rattlers: np.ndarray
    pressure: float
    params: ProtocolParams = field(repr=False)
    outline: np.ndarray = field(repr=False, default=None)
    contacts_before: ContactNetwork | None = field(repr=False, default=None)
    contacts_after: ContactNetwork | None = field(repr=False, default=None)
    pressure_after: float = math.nan
    positions_deflated: np.ndarray | None = field(repr=False, default=None)
    fire_steps: int = 0
    md_steps: int = 0

    @property
    def displacement(self) -> np.ndarray:
        """(N, 2) positions_after − positions_before."""
        return self.positions_after - self.positions_before

    @property
    def residual_displacement(self) -> np.ndarray | None:
        """(N, 2) positions_deflated − positions_before (plastic part), or None."""
        if self.positions_deflated is None:
            return None
        return self.positions_deflated - self.positions_before
