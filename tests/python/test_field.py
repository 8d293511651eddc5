"""isospline.Field against SciPy's map_coordinates, polynomial reproduction, world space."""
import numpy as np
import pytest
from scipy import ndimage

import isospline


@pytest.fixture
def data(rng):
    return rng.normal(size=(12, 13, 14)).astype(np.float32)  # z, y, x


def random_index_points(rng, shape_zyx, count=500, margin=0.0):
    hi = np.array(shape_zyx[::-1], dtype=float) - 1 - margin  # x, y, z
    return margin + rng.random((count, 3)) * (hi - margin)


def scipy_values(data, points_xyz, order, prefilter=True):
    coords = points_xyz[:, ::-1].T  # map_coordinates wants (z, y, x) rows
    return ndimage.map_coordinates(data.astype(np.float64), coords, order=order, mode="mirror", prefilter=prefilter)


def scipy_gradient(data, points_xyz, order, prefilter=True, h=1e-4):
    g = np.empty_like(points_xyz)
    for a in range(3):
        step = np.zeros(3)
        step[a] = h
        g[:, a] = (scipy_values(data, points_xyz + step, order, prefilter)
                   - scipy_values(data, points_xyz - step, order, prefilter)) / (2 * h)
    return g


def test_interpolation_spline_matches_scipy_order3(data, rng):
    f = isospline.Field(isospline.Volume(data), "bspline-interp", "mirror")
    p = random_index_points(rng, data.shape)
    np.testing.assert_allclose(f.value(p, index=True), scipy_values(data, p, 3), atol=2e-5)
    # Finite differences of SciPy's spline stay inside the cell away from the knots' kinks.
    q = random_index_points(rng, data.shape, margin=0.01)
    np.testing.assert_allclose(f.gradient(q, index=True), scipy_gradient(data, q, 3), atol=2e-4)


def test_interpolation_spline_passes_through_the_samples(data):
    f = isospline.Field(isospline.Volume(data))
    z, y, x = np.meshgrid(*[np.arange(n) for n in data.shape], indexing="ij")
    p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1).astype(float)
    np.testing.assert_allclose(f.value(p, index=True), data.ravel(), atol=2e-5)


def test_approximation_spline_matches_scipy_without_prefilter(data, rng):
    f = isospline.Field(isospline.Volume(data), "bspline-approx", "mirror")
    p = random_index_points(rng, data.shape)
    np.testing.assert_allclose(f.value(p, index=True), scipy_values(data, p, 3, prefilter=False), atol=2e-5)


def test_trilinear_matches_scipy_order1(data, rng):
    f = isospline.Field(isospline.Volume(data), "trilinear")
    p = random_index_points(rng, data.shape)
    np.testing.assert_allclose(f.value(p, index=True), scipy_values(data, p, 1), atol=1e-5)
    # Inside a cell the trilinear gradient is the derivative of the interpolant.
    q = np.floor(p) + 0.05 + 0.9 * (p - np.floor(p))
    q = np.minimum(q, np.array(data.shape[::-1]) - 1.0001)
    np.testing.assert_allclose(f.gradient(q, index=True), scipy_gradient(data, q, 1), atol=1e-3)


def polynomial(x, y, z):
    return 0.02 * x**3 - 0.3 * x * y + 0.5 * y**2 - 0.01 * x * y * z + z + 2


def polynomial_gradient(x, y, z):
    return np.stack([0.06 * x**2 - 0.3 * y - 0.01 * y * z, -0.3 * x + y - 0.01 * x * z, -0.01 * x * y + 1], axis=1)


def test_cubic_polynomials_are_reproduced_away_from_the_boundary(rng):
    n = 28
    z, y, x = np.meshgrid(*[np.arange(n, dtype=float)] * 3, indexing="ij")
    f = isospline.Field(isospline.Volume(polynomial(x, y, z).astype(np.float32)), "bspline-interp")
    # The mirror boundary disturbs a polynomial; the disturbance decays by 2 - sqrt(3) per sample.
    p = 11 + rng.random((300, 3)) * 5
    exact = polynomial(*p.T)
    np.testing.assert_allclose(f.value(p, index=True), exact, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(f.gradient(p, index=True), polynomial_gradient(*p.T), atol=1e-3)
    h = f.hessian(p, index=True)
    x0, y0, z0 = p.T
    expected = np.zeros((len(p), 3, 3))
    expected[:, 0, 0] = 0.12 * x0
    expected[:, 0, 1] = expected[:, 1, 0] = -0.3 - 0.01 * z0
    expected[:, 0, 2] = expected[:, 2, 0] = -0.01 * y0
    expected[:, 1, 1] = 1
    expected[:, 1, 2] = expected[:, 2, 1] = -0.01 * x0
    np.testing.assert_allclose(h, expected, atol=2e-3)


def test_trilinear_reproduces_linear_functions_everywhere(rng):
    n = 9
    z, y, x = np.meshgrid(*[np.arange(n, dtype=float)] * 3, indexing="ij")
    f = isospline.Field(isospline.Volume((x + 2 * y - 3 * z).astype(np.float32)), "trilinear")
    p = rng.random((200, 3)) * (n - 1)
    np.testing.assert_allclose(f.value(p, index=True), p @ [1, 2, -3], atol=1e-4)


def test_world_points_and_derivatives(data, rng):
    c, s = np.cos(0.4), np.sin(0.4)
    direction = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    spacing, origin = np.array([0.7, 1.3, 2.0]), np.array([5.0, -3.0, 8.0])
    v = isospline.Volume(data, spacing=spacing, origin=origin, direction=direction)
    f = isospline.Field(v)
    index = random_index_points(rng, data.shape, count=50, margin=0.5)
    m = direction @ np.diag(spacing)
    world = origin + index @ m.T
    np.testing.assert_allclose(f.value(world), f.value(index, index=True), atol=1e-9)
    g_index = f.gradient(index, index=True)
    np.testing.assert_allclose(f.gradient(world), g_index @ np.linalg.inv(m), atol=1e-9)
    h_index = f.hessian(index, index=True)
    minv = np.linalg.inv(m)
    np.testing.assert_allclose(f.hessian(world), minv.T @ h_index @ minv, atol=1e-9)


def test_shapes_outside_points_and_estimators(data):
    f = isospline.Field(isospline.Volume(data))
    p = np.array([[[1.0, 2.0, 3.0], [100.0, 0.0, 0.0]]])  # (1, 2, 3)
    assert f.value(p, index=True).shape == (1, 2)
    assert f.gradient(p, index=True).shape == (1, 2, 3)
    assert f.hessian(p, index=True).shape == (1, 2, 3, 3)
    assert np.isnan(f.value(p, index=True)[0, 1])
    assert np.isnan(f.gradient(p, index=True)[0, 1]).all()
    for normals in ("analytic", "icd", "cd"):
        assert np.isfinite(f.gradient([[5.5, 6.5, 4.5]], normals=normals, index=True)).all()
    h = f.hessian([[5.5, 6.5, 4.5]], index=True)[0]
    np.testing.assert_allclose(h, h.T)
    assert f.reconstruction == "bspline-interp" and f.boundary == "mirror"


def test_field_errors(data):
    v = isospline.Volume(data)
    with pytest.raises(ValueError, match="reconstruction: must be one of bspline-approx, bspline-interp, trilinear"):
        isospline.Field(v, "cubic")
    with pytest.raises(ValueError, match="boundary: must be one of mirror, periodic"):
        isospline.Field(v, boundary="clamp")
    f = isospline.Field(v)
    with pytest.raises(ValueError, match=r"points: must be an array of shape \(N, 3\)"):
        f.value(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="normals: must be one of analytic, icd, cd"):
        f.gradient(np.zeros((1, 3)), normals="sobel")
