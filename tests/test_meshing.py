"""gmsh meshes: curved nodes, named boundaries, grading, cache."""

import subprocess
import sys

import numpy as np
import pytest

import screenfem as sf
from screenfem.meshing import mesh_geometry


@pytest.mark.parametrize("r_in", [0.1, 1e-3])
def test_boundaries_and_curved_nodes(r_in):
    mesh = mesh_geometry(sf.Annulus(r_in, 1.0), 0.2, cache=False)
    assert set(mesh.boundaries) == {"inner", "outer"}
    nv = mesh.nvertices
    for name, radius in (("inner", r_in), ("outer", 1.0)):
        f = mesh.boundaries[name]
        verts = mesh.p[:, mesh.facets[:, f]].reshape(2, -1)
        mids = mesh.doflocs[:, nv + f]  # edge nodes of MeshTri2
        np.testing.assert_allclose(np.hypot(*verts), radius, rtol=1e-12)
        np.testing.assert_allclose(np.hypot(*mids), radius, rtol=1e-12)
    assert len(mesh.boundaries["inner"]) + len(mesh.boundaries["outer"]) == len(mesh.boundary_facets())


def test_element_count_grows_logarithmically():
    counts = [mesh_geometry(sf.Annulus(ri, 1.0), 0.1).nelements for ri in (1e-2, 1e-3, 1e-4)]
    # size ∝ distance from the grain: each decade of r_out/r_in adds a constant number
    steps = np.diff(counts)
    assert steps[1] == pytest.approx(steps[0], rel=0.25)
    assert counts[2] < 2 * counts[0]


def test_cache_reuses_file(tmp_path, monkeypatch):
    monkeypatch.setenv("SCREENFEM_MESH_CACHE", str(tmp_path))
    geom = sf.Annulus(0.25, 1.0)
    m1 = mesh_geometry(geom, 0.3)
    files = list(tmp_path.glob("*.msh"))
    assert len(files) == 1
    stamp = files[0].stat().st_mtime_ns
    from screenfem.meshing import _mesh_cached, _mesh_order

    _mesh_cached.cache_clear()
    _mesh_order.cache_clear()
    m2 = mesh_geometry(geom, 0.3)
    assert files[0].stat().st_mtime_ns == stamp
    np.testing.assert_array_equal(m1.doflocs, m2.doflocs)
    assert not list(tmp_path.glob("*.tmp*"))


def test_import_is_light():
    code = (
        "import sys, screenfem; screenfem.radial_displacement(0.5, r_in=0.1, r_out=1, lam=3, mu=5);"
        "bad = [m for m in ('gmsh', 'numba', 'matplotlib', 'dask') if m in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_quartic_lift_keeps_interpolation_optimal_where_curvature_varies():
    """P3 nodal interpolation on the 15-node lift of a two-mode perturbed container: O(h⁴).

    The change of curvature along a boundary edge gives its move onto the exact
    curve an O(h³) cubic part; continued into the triangle by anything but a
    cubic it leaves the map's 4th derivatives O(h³) and the rate falls to ~3.6.
    """
    import skfem

    from screenfem.forms import scalar_basis

    geom = sf.PerturbedAnnulus(0.1, 1.0, modes=((3, 0.1, 0.0), (5, 0.03, 1.0)), offset=(0.1, 0.05))

    def field(x):
        return np.sin(2 * x[0]) * np.cos(3 * x[1])

    hs, errs = (0.2, 0.1, 0.05), []
    for h in hs:
        m = sf.mesh_geometry(geom, h, order=4)
        b = scalar_basis(m, 3)
        bq = skfem.CellBasis(m, b.elem, intorder=14)
        diff = np.asarray(bq.interpolate(field(b.doflocs))) - field(np.asarray(bq.global_coordinates()))
        errs.append(np.sqrt(np.sum(diff**2 * bq.dx)))
    rate = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert rate > 3.85, (rate, errs)
