"""isospline.Volume and isospline.load: zero-copy, dtypes and layouts, geometry, errors."""
import gc

import numpy as np
import pytest

import isospline


def address(a):
    return a.__array_interface__["data"][0]


def test_float32_c_contiguous_is_not_copied(rng):
    a = rng.random((10, 11, 12), dtype=np.float32)
    v = isospline.Volume(a)
    assert address(v.array) == address(a)
    assert np.shares_memory(v.array, a)
    assert not v.array.flags.writeable
    # The volume keeps the caller's buffer alive.
    expected = a.copy()
    del a
    gc.collect()
    np.testing.assert_array_equal(v.array, expected)


def test_field_and_render_see_the_callers_samples(rng):
    a = np.zeros((8, 8, 8), dtype=np.float32)
    a[3:5, 3:5, 3:5] = 1
    v = isospline.Volume(a)
    f = isospline.Field(v, "trilinear")
    assert f.value([[3, 3, 3]], index=True)[0] == 1.0
    assert f.value([[0, 0, 0]], index=True)[0] == 0.0


@pytest.mark.parametrize(
    "make",
    [
        lambda a: a.astype(np.int16),
        lambda a: a.astype(np.uint8),
        lambda a: a.astype(np.int32),
        lambda a: a.astype(np.float64),
        lambda a: a.astype(">f4"),
        lambda a: a.astype(">i2"),
        lambda a: np.asfortranarray(a),
        lambda a: a[:, ::-1, :],
        lambda a: np.repeat(a, 2, axis=2)[:, :, ::2],
    ],
    ids=["int16", "uint8", "int32", "float64", "big-endian f4", "big-endian i2", "fortran", "reversed", "strided"],
)
def test_other_dtypes_and_layouts_are_converted(rng, make):
    base = (rng.random((6, 7, 8)) * 100).astype(np.float32).round()
    a = make(base)
    v = isospline.Volume(a)
    assert v.shape == a.shape
    np.testing.assert_array_equal(v.array, np.asarray(a, dtype=np.float32))
    assert not np.shares_memory(v.array, a)


def test_source_type_follows_dtype():
    assert isospline.Volume(np.zeros((2, 2, 2), np.int16)).source_type == "int16"
    assert isospline.Volume(np.zeros((2, 2, 2), np.float64)).source_type == "float64"


def test_geometry():
    a = np.zeros((4, 5, 6), dtype=np.float32)  # nz, ny, nx
    c, s = np.cos(0.3), np.sin(0.3)
    direction = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    v = isospline.Volume(a, spacing=(0.5, 2, 3), origin=(10, -20, 30), direction=direction)
    assert v.shape == (4, 5, 6)
    assert v.spacing == (0.5, 2.0, 3.0)
    assert v.origin == (10.0, -20.0, 30.0)
    np.testing.assert_allclose(v.direction, direction)
    m = v.world_from_index
    assert m.shape == (4, 4)
    index = np.array([5.0, 4.0, 3.0])  # x, y, z
    world = np.array([10, -20, 30]) + direction @ np.diag([0.5, 2, 3]) @ index
    np.testing.assert_allclose(m @ np.append(index, 1), np.append(world, 1))
    assert v.range == (0.0, 0.0)


def test_range(rng):
    a = rng.normal(size=(5, 5, 5)).astype(np.float32)
    assert v_range(a) == (float(a.min()), float(a.max()))


def v_range(a):
    return isospline.Volume(a).range


@pytest.mark.parametrize(
    "array, message",
    [
        (np.zeros((4, 4), np.float32), "array: must be 3-D"),
        (np.zeros((2, 3, 4, 5), np.float32), "array: must be 3-D"),
        (np.zeros((0, 4, 4), np.float32), "array: dimension 2 is 0, must be positive"),
        (np.zeros((3, 3, 3), np.complex64), "array: must hold real numbers"),
        (np.zeros((3, 3, 3), bool), "array: must hold real numbers"),
    ],
)
def test_bad_arrays_raise_value_error(array, message):
    with pytest.raises(ValueError, match=message):
        isospline.Volume(array)


def test_nan_and_inf_raise_unless_allowed():
    a = np.ones((4, 4, 4), np.float32)
    a[1, 2, 3] = np.nan
    a[0, 0, 0] = np.inf
    with pytest.raises(ValueError, match="array: 2 samples are NaN or Inf"):
        isospline.Volume(a)
    v = isospline.Volume(a, allow_nonfinite=True)
    assert np.isfinite(v.array).all()
    assert np.isnan(a[1, 2, 3])  # the caller's array is left alone


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(spacing=(1, 2)), "spacing: needs 3 comma-separated values, got '1,2'"),
        (dict(spacing=(1, 2, 3, 4)), "spacing: needs 3 comma-separated values, got '1,2,3,4'"),
        (dict(spacing=("a", 1, 1)), "spacing: 'a,1,1' is not a comma-separated list of 3 numbers"),
        (dict(spacing=(1, 0, 1)), "spacing: spacings must be positive"),
        (dict(spacing=(1, float("nan"), 1)), "spacing: '1,nan,1' is not a comma-separated list"),
        (dict(spacing=5), "spacing: needs 3 values"),
        (dict(origin=(1, 2)), "origin: needs 3 comma-separated values, got '1,2'"),
        (dict(origin=("x", 0, 0)), "origin: 'x,0,0' is not a comma-separated list of 3 numbers"),
        (dict(direction=np.eye(2)), "direction: must be a 3x3 matrix"),
        (dict(direction=[["a", 0, 0], [0, 1, 0], [0, 0, 1]]), "direction: must be a 3x3 matrix of numbers"),
        (dict(direction=np.zeros((3, 3))), "array: geometry: direction column 0 is zero or not finite"),
    ],
)
def test_bad_geometry_raises_value_error(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        isospline.Volume(np.zeros((3, 3, 3), np.float32), **kwargs)


def test_spacing_message_is_the_command_lines(exe, tmp_path):
    import subprocess

    raw = tmp_path / "v.raw"
    raw.write_bytes(bytes(27))
    cli = subprocess.run([str(exe), "info", str(raw), "--raw", "3,3,3", "--spacing", "1,2"],
                         capture_output=True, text=True)
    assert cli.returncode == 1
    with pytest.raises(ValueError) as python:
        isospline.Volume(np.zeros((3, 3, 3), np.float32), spacing=(1, 2))
    # The CLI says `isospline: error: --spacing: <why>`; Python names the keyword.
    why = cli.stderr.strip().split("--spacing: ", 1)[1]
    assert str(python.value) == "spacing: " + why


def test_load_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        isospline.load(tmp_path / "missing.nrrd")
    assert e.value.filename == str(tmp_path / "missing.nrrd")


def test_load_bad_content_is_value_error(tmp_path):
    bad = tmp_path / "bad.nrrd"
    bad.write_text("NRRD0004\ntype: nonsense\n\n")
    with pytest.raises(ValueError, match="bad.nrrd"):
        isospline.load(bad)


def test_load_raw(tmp_path):
    data = (np.arange(4 * 5 * 6, dtype=np.int16) - 50).reshape(6, 5, 4)  # z, y, x
    path = tmp_path / "v.raw"
    path.write_bytes(b"\0" * 8 + data.astype(">i2").tobytes())
    v = isospline.load(path, raw=(4, 5, 6), type="int16", endian="big", spacing=(1, 2, 3), offset=8)
    assert v.shape == (6, 5, 4)
    assert v.spacing == (1.0, 2.0, 3.0)
    np.testing.assert_array_equal(v.array, data)
    with pytest.raises(ValueError, match="type: unknown voxel type 'int7'"):
        isospline.load(path, raw=(4, 5, 6), type="int7")
    with pytest.raises(ValueError, match="endian: must be little or big"):
        isospline.load(path, raw=(4, 5, 6), endian="middle")
    with pytest.raises(ValueError, match="raw: needs 3 comma-separated values"):
        isospline.load(path, raw=(4, 5))
    with pytest.raises(ValueError, match="type: is a raw option"):
        isospline.load(path, type="int16")
    with pytest.raises(TypeError):
        isospline.load(path, colour="red")


def test_load_real_ct(head_path):
    v = isospline.load(head_path)
    assert v.shape == (93, 64, 64)
    assert v.spacing == pytest.approx((3.2, 3.2, 1.5))
    assert v.source_type == "int16"
    lo, hi = v.range
    assert lo >= 0 and hi > 3000
