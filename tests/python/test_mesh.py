"""isospline.mesh and isospline.mesh_report: marching cubes of the spline, CGAL's checks."""
import numpy as np
import pytest

import isospline
from conftest import sphere_volume


@pytest.fixture(scope="module")
def sphere_field():
    return isospline.Field(sphere_volume(n=24, radius=0.6))


def test_mesh_arrays(sphere_field):
    vertices, faces, normals = isospline.mesh(sphere_field, 0.0)
    assert vertices.dtype == np.float32 and vertices.shape[1] == 3
    assert faces.dtype == np.uint32 and faces.shape[1] == 3
    assert normals.shape == vertices.shape
    assert faces.max() < len(vertices)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-5)
    # Outward normals of the sphere R - |p|: along +p.
    radial = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    assert (np.sum(normals * radial, axis=1) > 0.99).all()
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 0.6, atol=5e-3)


def test_mesh_report_of_a_sphere(sphere_field):
    report = isospline.mesh_report(sphere_field, 0.0, refine=2)
    assert report["valid"] and report["closed"] and report["outward"]
    assert report["components"] == 1 and report["border_edges"] == 0
    assert report["area"] == pytest.approx(4 * np.pi * 0.36, rel=5e-3)
    assert report["volume"] == pytest.approx(4 / 3 * np.pi * 0.216, rel=5e-3)
    assert report["self_intersecting"] is None
    # The same through the arrays (e.g. a mesh from another library).
    again = isospline.mesh_report(isospline.mesh(sphere_field, 0.0, refine=2), self_intersect=True)
    assert again["triangles"] == report["triangles"] and again["self_intersecting"] is False


def test_refine_snap_and_samples(sphere_field):
    coarse = isospline.mesh(sphere_field, 0.0)[1]
    fine = isospline.mesh(sphere_field, 0.0, refine=3)[1]
    assert len(fine) > 5 * len(coarse)
    vertices = isospline.mesh(sphere_field, 0.0, snap=True)[0]
    np.testing.assert_allclose(sphere_field.value(vertices), 0.0, atol=1e-5)
    raw = isospline.mesh(sphere_field.volume, 0.0, samples=True)
    assert isospline.mesh_report(raw, None)["closed"]
    # A Volume gets the default field.
    assert isospline.mesh(sphere_field.volume, 0.0)[1].shape == coarse.shape


def test_marching_cubes_against_exact_hits(sphere_field):
    """The accuracy test the module is for: mesh vertices against the exact surface along rays."""
    vertices, _, _ = isospline.mesh(sphere_field, 0.0)
    hits = isospline.first_hits(sphere_field, np.zeros(3), vertices, 0.0)  # from the centre outwards
    assert hits["hit"].all()
    error = np.abs(np.linalg.norm(vertices, axis=1) - hits["t"])
    assert error.max() < 5e-3
    snapped = isospline.mesh(sphere_field, 0.0, snap=True)[0]
    exact = isospline.first_hits(sphere_field, np.zeros(3), snapped, 0.0)["t"]
    assert np.abs(np.linalg.norm(snapped, axis=1) - exact).max() < 1e-4 < error.max()


@pytest.mark.parametrize("kwargs, message", [
    (dict(refine=0), "refine: must be between 1 and 64, got 0"),
    (dict(refine=65), "refine: must be between 1 and 64, got 65"),
    (dict(samples=True, snap=True), "samples: raw-sample marching cubes takes neither refine nor snap"),
    (dict(samples=True, refine=2), "samples: raw-sample marching cubes"),
])
def test_mesh_errors(sphere_field, kwargs, message):
    with pytest.raises(ValueError, match=message):
        isospline.mesh(sphere_field, 0.0, **kwargs)


@pytest.mark.parametrize("samples", [False, True])
def test_mesh_of_a_slab_is_an_error(samples):
    # A dimension of 1 has no cells: an empty mesh would look like a missed isovalue.
    slab = isospline.Volume(np.random.default_rng(1).random((6, 6, 1), dtype=np.float32))
    with pytest.raises(ValueError, match="mesh needs at least 2 samples per axis"):
        isospline.mesh(slab, 0.5, samples=samples)


def test_mesh_report_errors(sphere_field):
    with pytest.raises(ValueError, match="iso: an isovalue is required"):
        isospline.mesh_report(sphere_field)
    with pytest.raises(ValueError, match="faces: vertex index 7 out of range"):
        isospline.mesh_report((np.zeros((3, 3)), [[0, 1, 7]]))
    with pytest.raises(TypeError):
        isospline.mesh("volume.nrrd", 0.0)


SPHERE_SCENE = {"volume": {"generator": "sphere", "size": 24}, "surfaces": [{"iso": 0}],
                "image": {"width": 64, "height": 64}}


def test_compare_matches_the_command_line(exe, tmp_path):
    import json
    import subprocess
    scene = tmp_path / "sphere.json"
    scene.write_text(json.dumps(SPHERE_SCENE))
    report = tmp_path / "report.json"
    subprocess.run([str(exe), "compare", str(scene), "--refine", "1,2", "--report", str(report)],
                   check=True, capture_output=True)
    cli = json.loads(report.read_text())
    result = isospline.compare(str(scene), refine=[1, 2])
    assert result["iso"] == 0 and result["implicit_hits"] > 200  # the sphere covers ~9% of 64x64
    assert len(result["refinements"]) == 2
    for ours, theirs in zip(result["refinements"], cli):
        ours.pop("extraction_seconds"), theirs.pop("extraction_seconds")
        assert ours == theirs


def test_compare_converges_with_refinement():
    result = isospline.compare(SPHERE_SCENE, refine=[1, 2, 4])
    rms = [r["mesh_to_implicit"]["voxels"]["rms"] for r in result["refinements"]]
    # Marching cubes' chord error falls about 4x per halving of the cell (O(h^2)).
    assert rms[0] > rms[1] > rms[2]
    assert rms[0] / rms[2] > 6
    assert all(r["image_mismatch_fraction"] < 0.05 for r in result["refinements"])


def test_compare_rejects_bad_refinements():
    with pytest.raises(ValueError, match="refine"):
        isospline.compare(SPHERE_SCENE, refine=[0])
    with pytest.raises(ValueError, match="refine"):
        isospline.compare(SPHERE_SCENE, refine=["x"])
