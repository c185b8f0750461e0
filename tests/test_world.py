"""SphereWorld: construction, validity (Section 2.2 / Assumption 2) and serialisation."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from navgame import InvalidWorldError, SphereWorld


def _world(n: int = 2, **kw: object) -> SphereWorld:
    """A valid world: two obstacles on the x axis, the target above the origin."""
    oc = np.zeros((2, n))
    oc[0, 0], oc[1, 0] = 0.5, -0.5
    tc = np.zeros(n)
    tc[1] = 0.5
    args: dict[str, object] = {
        "rho0": 1.0,
        "obstacle_centers": oc,
        "obstacle_radii": [0.2, 0.1],
        "target_center": tc,
        "target_radius": 0.1,
    }
    args.update(kw)
    return SphereWorld(**args)  # type: ignore[arg-type]


def _numbers(msg: str) -> list[float]:
    return [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", msg)]


def test_public_import_and_error_type() -> None:
    import navgame

    assert navgame.SphereWorld is SphereWorld
    assert issubclass(InvalidWorldError, ValueError)


@pytest.mark.parametrize("n", [2, 3])
def test_valid_world_shapes(n: int) -> None:
    w = _world(n)
    assert (w.n, w.m, w.batch_shape) == (n, 2, ())
    assert w.obstacle_centers.dtype == np.float64
    assert bool(w.is_valid())
    # the smallest gap is obstacle 0 / boundary: 1 - 0.2 - 0.5
    assert float(w.min_gap()) == pytest.approx(0.3)
    w.check()


@pytest.mark.parametrize("n", [2, 3])
def test_no_obstacles(n: int) -> None:
    tc = np.zeros(n)
    for oc in (np.zeros((0, n)), []):
        w = SphereWorld(2.0, oc, [], tc, 0.5)
        assert w.m == 0
        assert w.obstacle_centers.shape == (0, n)
        assert bool(w.is_valid())
        assert float(w.min_gap()) == pytest.approx(1.5)
    assert bool(w.contains(np.zeros(n)))
    assert not bool(w.contains(np.full(n, 2.0)))


@pytest.mark.parametrize("n", [2, 3])
def test_obstacle_out_of_workspace(n: int) -> None:
    oc = np.zeros((1, n))
    oc[0, 0] = 0.95
    with pytest.raises(InvalidWorldError) as ei:
        _world(n, obstacle_centers=oc, obstacle_radii=[0.1])
    msg = str(ei.value)
    assert "obstacle 0 / boundary" in msg
    assert "shortfall 0.05" in msg


@pytest.mark.parametrize("n", [2, 3])
def test_obstacles_intersect(n: int) -> None:
    oc = np.zeros((2, n))
    oc[0, 0], oc[1, 0] = 0.5, 0.25
    with pytest.raises(InvalidWorldError) as ei:
        _world(n, obstacle_centers=oc, obstacle_radii=[0.2, 0.1])
    msg = str(ei.value)
    assert "obstacle 0 / obstacle 1" in msg
    assert "intersect" in msg
    assert "shortfall 0.05" in msg


def test_obstacles_touching_is_invalid() -> None:
    # closures must be disjoint: touching spheres (gap exactly 0) are rejected
    with pytest.raises(InvalidWorldError, match="obstacle 0 / obstacle 1"):
        SphereWorld(1.0, [[0.5, 0.0], [0.0, 0.0]], [0.25, 0.25], [0.0, 0.625], 0.125)


@pytest.mark.parametrize("n", [2, 3])
def test_obstacle_target_overlap(n: int) -> None:
    oc = np.zeros((1, n))
    oc[0, 1] = 0.3  # target at (0, 0.5) radius 0.1: gap 0.2 - 0.1 - 0.15 = -0.05
    with pytest.raises(InvalidWorldError) as ei:
        _world(n, obstacle_centers=oc, obstacle_radii=[0.15])
    msg = str(ei.value)
    assert "obstacle 0 / target" in msg
    assert "shortfall 0.05" in msg


def test_target_out_of_workspace() -> None:
    with pytest.raises(InvalidWorldError, match="target / boundary"):
        _world(target_center=[0.0, 0.95])


def test_separation_shortfall() -> None:
    # smallest gap 0.3 (obstacle 0 / boundary); demanding 0.35 leaves a shortfall of 0.05
    with pytest.raises(InvalidWorldError) as ei:
        _world(separation=0.35)
    msg = str(ei.value)
    assert "obstacle 0 / boundary" in msg
    assert "separation" in msg
    assert "shortfall 0.05" in msg
    _world(separation=0.3)  # exactly the required separation is fine
    w = _world(separation=0.35, validate=False)
    assert not bool(w.is_valid())


@pytest.mark.parametrize(
    "field, value",
    [
        ("rho0", np.nan),
        ("rho0", np.inf),
        ("target_radius", np.nan),
        ("target_center", [np.nan, 0.5]),
        ("target_center", [0.0, np.inf]),
        ("obstacle_centers", [[np.nan, 0.0], [-0.5, 0.0]]),
        ("obstacle_centers", [[0.5, -np.inf], [-0.5, 0.0]]),
        ("obstacle_radii", [0.2, np.nan]),
        ("separation", np.nan),
    ],
)
def test_nonfinite_rejected(field: str, value: object) -> None:
    with pytest.raises(InvalidWorldError, match="NaN or inf"):
        _world(**{field: value})


@pytest.mark.parametrize(
    "field, value, pattern",
    [
        ("obstacle_radii", [0.2, -0.1], "obstacle 1 has radius -0.1"),
        ("obstacle_radii", [0.0, 0.1], "obstacle 0 has radius 0"),
        ("target_radius", -0.1, "target_radius must be > 0"),
        ("target_radius", 0.0, "target_radius must be > 0"),
        ("rho0", -1.0, "rho0"),
        ("separation", -0.1, "separation must be >= 0"),
    ],
)
def test_nonpositive_sizes_rejected(field: str, value: object, pattern: str) -> None:
    with pytest.raises(InvalidWorldError, match=pattern):
        _world(**{field: value})


@pytest.mark.parametrize(
    "kw",
    [
        {"obstacle_centers": np.zeros((2, 3))},  # n mismatch with the target
        {"obstacle_centers": np.zeros((3, 2))},  # m mismatch with the radii
        {"obstacle_centers": np.zeros(4)},
        {"obstacle_radii": [[0.2, 0.1]]},  # radii must be (m,)
        {"target_center": np.zeros(4), "obstacle_centers": np.zeros((2, 4))},  # n = 4
        {"target_center": np.zeros(1), "obstacle_centers": np.zeros((2, 1))},  # n = 1
        {"target_center": 0.5},
        {"target_center": "abc"},
        {"obstacle_centers": np.zeros((3, 2, 2)), "target_center": np.zeros((2, 2))},  # batches disagree
    ],
)
def test_wrong_shapes_rejected(kw: dict[str, object]) -> None:
    with pytest.raises(InvalidWorldError):
        _world(**kw)


@pytest.mark.parametrize("n", [2, 3])
def test_batch_validated_per_world(n: int) -> None:
    B = 4
    base = _world(n)
    oc = np.broadcast_to(base.obstacle_centers, (B, 2, n)).copy()
    tc = np.broadcast_to(base.target_center, (B, n)).copy()
    w = SphereWorld(1.0, oc, base.obstacle_radii, tc, 0.1)
    assert w.batch_shape == (B,)
    assert w.is_valid().shape == (B,)
    assert w.min_gap().shape == (B,)
    oc[2, 1, 0] = -0.95  # obstacle 1 of world 2 sticks out by 0.05
    with pytest.raises(InvalidWorldError) as ei:
        SphereWorld(1.0, oc, base.obstacle_radii, tc, 0.1)
    msg = str(ei.value)
    assert re.search(r"world \(?(np\.int\d+\()?2\b", msg), msg
    assert "obstacle 1 / boundary" in msg
    assert "shortfall 0.05" in msg
    bad = SphereWorld(1.0, oc, base.obstacle_radii, tc, 0.1, validate=False)
    np.testing.assert_array_equal(bad.is_valid(), [True, True, False, True])
    sub = w[1]
    assert sub.batch_shape == ()
    np.testing.assert_array_equal(sub.obstacle_centers, base.obstacle_centers)


def test_shared_target_broadcasts_over_obstacle_batch() -> None:
    base = _world()
    oc = np.broadcast_to(base.obstacle_centers, (3, 2, 2)).copy()
    w = SphereWorld(1.0, oc, base.obstacle_radii, base.target_center, 0.1)
    assert w.batch_shape == (3,)
    assert w.is_valid().shape == (3,)


def test_batch_second_world_target_overlap() -> None:
    oc = np.array([[[0.5, 0.0]], [[0.0, 0.3]]])
    tc = np.array([[0.0, 0.5], [0.0, 0.5]])
    with pytest.raises(InvalidWorldError) as ei:
        SphereWorld(1.0, oc, [0.15], tc, 0.1)
    msg = str(ei.value)
    assert re.search(r"world \(?(np\.int\d+\()?1\b", msg), msg
    assert "obstacle 0 / target" in msg


@pytest.mark.parametrize("n", [2, 3])
def test_dict_round_trip(n: int) -> None:
    w = _world(n, separation=0.01)
    d = w.to_dict()
    d2 = json.loads(json.dumps(d))  # JSON friendly
    w2 = SphereWorld.from_dict(d2)
    assert w2.rho0 == w.rho0 and w2.target_radius == w.target_radius and w2.separation == w.separation
    np.testing.assert_array_equal(w2.obstacle_centers, w.obstacle_centers)
    np.testing.assert_array_equal(w2.obstacle_radii, w.obstacle_radii)
    np.testing.assert_array_equal(w2.target_center, w.target_center)
    assert w2.to_dict() == d
    # m = 0 survives the round trip too
    w0 = SphereWorld(1.0, np.zeros((0, n)), [], np.zeros(n), 0.1)
    w0b = SphereWorld.from_dict(json.loads(json.dumps(w0.to_dict())))
    assert w0b.m == 0 and w0b.n == n


def test_from_dict_rejects_unknown_and_missing_keys() -> None:
    d = _world().to_dict()
    with pytest.raises(InvalidWorldError, match="unknown world key.*obstacle_speed"):
        SphereWorld.from_dict({**d, "obstacle_speed": 1.0})
    d.pop("target_radius")
    with pytest.raises(InvalidWorldError, match="target_radius"):
        SphereWorld.from_dict(d)
    d = _world().to_dict()
    d.pop("separation")  # optional
    SphereWorld.from_dict(d)


def test_replace_revalidates_and_rejects_unknown() -> None:
    w = _world()
    w2 = w.replace(target_radius=0.05)
    assert w2.target_radius == 0.05
    with pytest.raises(InvalidWorldError, match="obstacle 0 / boundary"):
        w.replace(rho0=0.65)
    with pytest.raises(TypeError, match="unknown SphereWorld field"):
        w.replace(speed=1.0)


def test_contains() -> None:
    w = _world()
    pts = np.array([[0.0, 0.0], [0.5, 0.0], [0.99, 0.0], [1.01, 0.0], [0.5, 0.25]])
    np.testing.assert_array_equal(w.contains(pts), [True, False, True, False, True])


@pytest.mark.parametrize("m", [0, 1, 3, 8])
@pytest.mark.parametrize("n", [2, 3])
def test_pairwise_gaps_match_each_pair_measured_on_its_own(m: int, n: int) -> None:
    """Every column of pairwise_gaps (batched) is the boundary-to-boundary gap its name says, measured one
    pair at a time with math.dist."""
    import math

    from navgame.core.world import pairwise_gaps

    rng = np.random.default_rng(10 * m + n)
    rho0, r_t = 1.3, 0.1
    oc = rng.normal(size=(4, 3, m, n))
    tc = rng.normal(size=(4, 3, n))
    radii = rng.uniform(0.05, 0.3, m)
    gaps, names = pairwise_gaps(rho0, oc, radii, tc, r_t)
    assert gaps.shape == (4, 3, len(names)) and len(set(names)) == len(names) == 1 + 2 * m + m * (m - 1) // 2
    origin = [0.0] * n
    for b in np.ndindex(4, 3):
        for col, name in enumerate(names):
            words = name.split(" / ")
            centers, radius = [], []
            for w in words:
                if w == "boundary":
                    continue
                if w == "target":
                    centers.append(tc[b]), radius.append(r_t)
                else:
                    j = int(w.split()[1])
                    centers.append(oc[b][j]), radius.append(radii[j])
            if "boundary" in words:
                want = rho0 - radius[0] - math.dist(centers[0], origin)
            else:
                want = math.dist(centers[0], centers[1]) - radius[0] - radius[1]
            assert gaps[b + (col,)] == pytest.approx(want, abs=1e-12), name
