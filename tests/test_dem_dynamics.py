"""Conservation laws and error reporting of the screenfem.dem integrator."""

import dataclasses

import numpy as np
import pytest

pytest.importorskip("numba")

from screenfem.dem import (  # noqa: E402
    BlowUpError,
    BufferOverflowError,
    ContactLaw,
    DiskSystem,
    Numerics,
    ProtocolParams,
    compress,
    random_packing,
)


def _free_cluster(law, seed=3, n=60, grow=1.08):
    """Disks of a random packing, grown to overlap, in free space, moving."""
    p = random_packing(n, packing_fraction=0.45, seed=seed)
    s = DiskSystem(p.positions, p.radii * grow, None, law, Numerics(dt=1e-4))
    rng = np.random.default_rng(seed)  # fixed seed: initial velocities and spins
    s.set_velocities(rng.normal(0, 0.5, (n, 2)), rng.normal(0, 2.0, n))
    return s


def _momenta(s):
    m = s.masses
    x, v = s.positions, s.velocities
    inertia = 0.5 * m * s.radii**2
    p = (m[:, None] * v).sum(axis=0)
    ang = np.sum(m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) + inertia * s.omegas)
    return p, ang


def test_newton_third_law_on_a_cluster():
    s = _free_cluster(ContactLaw())
    s.run(20)
    assert s.contacts().pairs.shape[0] > 10
    f, x, t = s.forces, s.positions, s.torques
    scale = np.abs(f).sum()
    np.testing.assert_allclose(f.sum(axis=0), 0.0, atol=1e-12 * scale)
    # pair torques balance too: Σ x × F + Σ τ = 0
    total = np.sum(x[:, 0] * f[:, 1] - x[:, 1] * f[:, 0]) + t.sum()
    assert abs(total) < 1e-11 * scale


def test_momentum_conserved_without_walls():
    s = _free_cluster(ContactLaw())  # friction and damping on
    p0, l0 = _momenta(s)
    s.run(2000)
    p1, l1 = _momenta(s)
    # velocity Verlet conserves both exactly up to rounding
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-10)
    assert l1 == pytest.approx(l0, abs=1e-9)


def test_energy_conserved_without_damping_and_friction():
    law = ContactLaw(gamma_n=0.0, mu=0.0)
    s = _free_cluster(law, grow=1.06)
    e = []
    for _ in range(30):
        s.run(100)
        e.append(s.kinetic_energy() + s.contacts().elastic_energy)
    e = np.array(e)
    assert s.contacts().pairs.shape[0] > 0
    # velocity Verlet: bounded O(dt²) fluctuation, no drift; 1e-4 at dt = 1e-4
    assert np.ptp(e) / e.mean() < 1e-4


def test_friction_dissipates_energy():
    # the same cluster with friction must lose energy, or the test above proves little
    s = _free_cluster(ContactLaw(gamma_n=0.0, mu=0.5), grow=1.06)
    e0 = s.kinetic_energy() + s.contacts().elastic_energy
    s.run(3000)
    assert s.kinetic_energy() + s.contacts().elastic_energy < 0.99 * e0


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"mu": -0.1}, "mu"), ({"kn": 0.0}, "kn"), ({"gamma_n": -1.0}, "gamma_n"),
    ({"density": float("nan")}, "density"),
])
def test_bad_contact_law(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ContactLaw(**kwargs)


def test_negative_radius_rejected():
    with pytest.raises(ValueError, match="radius"):
        DiskSystem([[0, 0], [1, 0]], [0.35, -0.49], None, ContactLaw(), Numerics(dt=1e-4))
    with pytest.raises(ValueError, match="radii"):
        random_packing(10, radii=(-0.35, 0.49))


def test_bad_protocol_parameters():
    with pytest.raises(ValueError, match="pressure"):
        ProtocolParams(pressure=-1.0)
    with pytest.raises(ValueError, match="dt"):
        Numerics(dt=0.0)


@pytest.fixture(scope="module")
def small_packing():
    # seed 11: a 60-disk packing at P~ = 1e-4 (fast to reach)
    return compress(random_packing(60, seed=11), ProtocolParams(pressure=1e-4))


def test_dt_too_large_detected_as_blowup(small_packing):
    p = small_packing.packing
    law = small_packing.params.law
    dt_ok = small_packing.params.numerics.dt
    s = DiskSystem(p.positions, p.radii, p.container, law, Numerics(dt=200 * dt_ok))
    rng = np.random.default_rng(0)  # fixed seed: a kick that excites the stiff contacts
    s.set_velocities(rng.normal(0, 1.0, (p.n, 2)))
    with pytest.raises(BlowUpError, match="dt"):
        s.run(2000)
    # the default step survives the same kick
    s = DiskSystem(p.positions, p.radii, p.container, law, Numerics(dt=dt_ok))
    s.set_velocities(rng.normal(0, 1.0, (p.n, 2)))
    s.run(2000)


def test_neighbour_overflow_reported(small_packing):
    p = small_packing.packing
    num = dataclasses.replace(small_packing.params.numerics, neighbors_per_disk=1)
    s = DiskSystem(p.positions, p.radii, p.container, small_packing.params.law, num)
    with pytest.raises(BufferOverflowError, match="neighbors_per_disk"):
        s.refresh()


def test_viscous_drag_decays_exponentially():
    s = DiskSystem([[0.0, 0.0]], [0.35], None, ContactLaw(), Numerics(dt=1e-4))
    s.set_velocities([[1.0, -2.0]], [3.0])
    s.run(1000, drag=50.0)
    # free disk: v(t) = v0 exp(-drag t), applied exactly at every half kick
    np.testing.assert_allclose(s.velocities[0], np.array([1.0, -2.0]) * np.exp(-5.0), rtol=1e-12)
    assert s.omegas[0] == pytest.approx(3.0 * np.exp(-5.0), rel=1e-12)
    with pytest.raises(ValueError, match="drag"):
        s.run(1, drag=-1.0)
