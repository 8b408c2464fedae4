"""disco_core.geometry: quaternion/matrix round trips and transform algebra."""
import numpy as np

from disco_core.geometry import invert_transform, make_transform, matrix_to_quat, quat_to_matrix, transform_points


def _random_quats(n, rng):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_quaternion_round_trip_preserves_rotation():
    rng = np.random.default_rng(0)
    q = _random_quats(200, rng)
    R = quat_to_matrix(q)
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    q2 = matrix_to_quat(R)
    # q and -q are the same rotation: compare up to sign
    assert np.allclose(np.abs(np.sum(q * q2, axis=1)), 1.0, atol=1e-9)
    assert np.all(q2[:, 3] >= 0)


def test_known_rotation_about_z():
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    R = quat_to_matrix([0, 0, np.sin(np.pi / 8), np.cos(np.pi / 8)])
    assert np.allclose(R, [[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_invert_and_apply():
    rng = np.random.default_rng(1)
    T = make_transform(quat_to_matrix(_random_quats(1, rng)[0]), rng.normal(size=3))
    p = rng.normal(size=(10, 3))
    assert np.allclose(transform_points(invert_transform(T), transform_points(T, p)), p)
    assert np.allclose(invert_transform(T) @ T, np.eye(4))
