"""Bad arrays and parameters raise ValueError with the CLI's messages (Scenario::validate)."""

import numpy as np
import pytest

import podsearch


def grid():
    free = np.ones((6, 8), dtype=bool)
    free[2, 3] = False
    pod = np.full((6, 8), 0.5, dtype=np.float64)
    robots = np.array([[0.5, 0.5], [6.5, 4.5]])
    return free, pod, robots


def test_arrays_build_a_scenario():
    free, pod, robots = grid()
    sc = podsearch.Scenario(free, pod, robots, seed=3, iterations=2, beta=[0.2, 0.5],
                            sensing="at_goal", name="tiny")
    assert (sc.width, sc.height, sc.name) == (8, 6, "tiny")
    assert sc.pod.dtype == np.float32 and sc.pod[2, 3] == 0 and sc.pod[0, 0] == 0.5
    np.testing.assert_array_equal(sc.free, free)
    np.testing.assert_array_equal(sc.robots, robots)
    assert sc.params["seed"] == 3 and sc.params["sensing"] == "at_goal"
    assert sc.team["beta"] == [0.2, 0.5] and sc.team["u_max"] is None
    # float32 maps, lists of pairs and integer positions are accepted
    sc2 = podsearch.Scenario(free, pod.astype(np.float32), [(0.5, 0.5), (6, 4)])
    assert sc2.robots.dtype == np.float64
    sim = podsearch.Simulation(sc, backend="cpu")
    sim.run(2)
    assert sim.iteration == 2
    a = podsearch.Scenario(free, pod, robots, alpha=0.01, confidence=0.98)
    assert a.params["samples"] == 390


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda f, p, r: (f.astype(np.float64), p, r),
         "<scenario>: field `grid`: `free` must be a bool array (true = free cell), got dtype float64"),
        (lambda f, p, r: (f[0], p, r),
         "<scenario>: field `grid`: `free` must be a 2-D (H, W) bool array (true = free cell), got shape [8]"),
        (lambda f, p, r: (f, p[:5], r),
         "<scenario>: field `pod`: shape [5, 8] does not match the grid [6, 8] (rows, cols)"),
        (lambda f, p, r: (f, p.astype(np.int64), r),
         "<scenario>: field `pod`: must be a float32 or float64 array, got dtype int64"),
        (lambda f, p, r: (f, _set(p, (1, 2), np.nan), r),
         "<scenario>: field `pod`: value NaN at [1, 2] is negative or not finite"),
        (lambda f, p, r: (f, _set(p, (4, 7), -1.0), r),
         "<scenario>: field `pod`: value -1 at [4, 7] is negative or not finite"),
        (lambda f, p, r: (f, _set(p, (0, 1), np.inf), r),
         "<scenario>: field `pod`: value inf at [0, 1] is negative or not finite"),
        (lambda f, p, r: (f, p, np.zeros((2, 3))),
         "<scenario>: field `robots.positions`: `robots` must be an (n, 2) array of (x, y) points, got shape [2, 3]"),
        (lambda f, p, r: (f, p, np.array([["a", "b"]])),
         "<scenario>: field `robots.positions`: `robots` must be a float array of (x, y) points, got dtype <U1"),
        (lambda f, p, r: (f, p, np.array([[0.5, 0.5], [3.5, 2.5]])),
         "<scenario>: field `robots.positions[1]`: (3.5, 2.5) is inside an obstacle (cell row 2, col 3)"),
        (lambda f, p, r: (f, p, np.array([[0.5, 0.5], [8.5, 2.5]])),
         "<scenario>: field `robots.positions[1]`: (8.5, 2.5) is outside the 8 x 6 grid"),
        (lambda f, p, r: (f, p, np.array([[0.5, 0.5], [0.7, 0.2]])),
         "<scenario>: field `robots.positions[1]`: (0.7, 0.2) shares cell (row 0, col 0) with robot 0; robots need distinct cells"),
        (lambda f, p, r: (f, p, np.array([[0.5, np.nan]])),
         "<scenario>: field `robots.positions[0]`: (0.5, NaN) is outside the 8 x 6 grid"),
        (lambda f, p, r: (f, p, np.zeros((0, 2))),
         "<scenario>: field `robots`: at least one robot is needed"),
    ],
)
def test_bad_arrays(change, message):
    with pytest.raises(ValueError) as e:
        podsearch.Scenario(*change(*grid()))
    assert str(e.value) == message


def _set(a, idx, v):
    a = a.copy()
    a[idx] = v
    return a


@pytest.mark.parametrize(
    "params, message",
    [
        (dict(beta=1.5), "<scenario>: field `search.beta`: must be in (0, 1], got 1.5"),
        (dict(sensing_radius=0), "<scenario>: field `search.sensing_radius`: must be in (0, "),
        (dict(u_max=[1.0]), "<scenario>: field `robots.u_max`: 1 values for 2 robots: give one per robot, or one for all"),
        (dict(samples=0), "<scenario>: field `search.samples`: must be in 1..=1048576, got 0"),
        (dict(dt=-1.0), "<scenario>: field `search.dt`: must be in [1e-4, 1e4], got -1"),
        (dict(sensing="everywhere"), '<scenario>: field `search.sensing`: `everywhere`: expected "swept" or "at_goal"'),
        (dict(failures=[(5, 1)]), "<scenario>: field `failures[0].robot`: robot 5 does not exist: the scenario has 2 robots (0..=1)"),
        (dict(alpha=0.01), "<scenario>: field `search.samples`: give either `samples` or both `alpha` and `confidence`"),
        (dict(goal_tolerance=1.0), "<scenario>: field `search.goal_tolerance`: must be in [0, 1)"),
    ],
)
def test_bad_params(params, message):
    with pytest.raises(ValueError) as e:
        podsearch.Scenario(*grid(), **params)
    assert str(e.value).startswith(message)


def test_unknown_keyword_is_a_type_error():
    with pytest.raises(TypeError, match="unexpected keyword argument 'betta'"):
        podsearch.Scenario(*grid(), betta=0.3)


def test_load_errors(tmp_path):
    with pytest.raises(OSError, match="missing.toml"):
        podsearch.Scenario.load(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid\n")
    with pytest.raises(ValueError, match="bad.toml"):
        podsearch.Scenario.load(bad)


def test_free_functions_validate():
    free, _, robots = grid()
    labels = podsearch.voronoi_labels(free, robots)
    assert labels.dtype == np.int32 and labels[2, 3] == -1
    assert set(np.unique(labels)) == {-1, 0, 1}
    with pytest.raises(ValueError, match=r"robots.positions\[1\]`: \(3.5, 2.5\) is inside an obstacle"):
        podsearch.voronoi_labels(free, [[0.5, 0.5], [3.5, 2.5]])
    f = podsearch.navigation_function(free, labels, 0, (0, 0))
    assert f.shape == (7, 9) and f[0, 0] == 0 and f[0, 1] == 1 and np.isinf(f).any()
    with pytest.raises(ValueError, match="not a corner of any cell of robot 0's region D_0"):
        podsearch.navigation_function(free, labels, 0, (8, 6))
    with pytest.raises(ValueError, match="vertices run 0..=8, 0..=6"):
        podsearch.navigation_function(free, labels, 0, (9, 0))
    with pytest.raises(ValueError, match="robot 2: no cell carries this label"):
        podsearch.navigation_function(free, labels, 2, (0, 0))
    bad = labels.copy()
    bad[2, 3] = 0
    with pytest.raises(ValueError, match=r"labels: value 0 at \[2, 3\]"):
        podsearch.navigation_function(free, bad, 0, (0, 0))
    with pytest.raises(ValueError, match="labels: shape"):
        podsearch.navigation_function(free, labels[:, :4], 0, (0, 0))


def test_keywords_follow_the_command_lines_rules(tmp_path):
    """One override path (podsearch::params): a new seed redraws random placements as
    `run --seed` does, failures are added to the file's as `--fail` does, and the bounds and
    names come from the library's one table."""
    text = """[grid]
width = 16
height = 16
[pod]
gaussians = [{ x = 5.0, y = 5.0, sigma = 2.0, weight = 1.0 }]
[robots]
random = 4
[search]
beta = 0.2
sensing_radius = 1.0
u_max = 1.0
samples = 20
iterations = 3
seed = SEED
[[failures]]
robot = 0
iteration = 2
"""
    one = tmp_path / "one.toml"
    one.write_text(text.replace("SEED", "1"))
    nine = tmp_path / "nine.toml"
    nine.write_text(text.replace("SEED", "9"))
    sc = podsearch.Scenario.load(str(one)).replace(seed=9, failures=[(1, 1)])
    np.testing.assert_array_equal(sc.robots, podsearch.Scenario.load(str(nine)).robots)
    assert not np.array_equal(sc.robots, podsearch.Scenario.load(str(one)).robots)
    assert sc.failures == [(0, 2), (1, 1)]
    # every [search] key is a keyword, and nothing else is
    assert set(sc.params) == {"beta", "sensing_radius", "u_max", "samples", "iterations",
                              "seed", "dt", "max_control_steps", "goal_tolerance",
                              "sample_attempts", "candidates", "sensing", "execution",
                              "partition"}
    with pytest.raises(ValueError, match=r"field `search.candidates`: must be in 1..=1024, got 1025"):
        sc.replace(candidates=1025)
    with pytest.raises(ValueError, match=r'field `search.sensing`: `sideways`: expected "swept" or "at_goal"'):
        sc.replace(sensing="sideways")
    with pytest.raises(ValueError, match=r'field `search.execution`: `later`: expected "sync" or "async"'):
        sc.replace(execution="later")
    # an asynchronous run from Python: robots busy the whole time
    a = sc.replace(execution="async", partition="geodesic")
    assert (a.params["execution"], a.params["partition"]) == ("async", "geodesic")
    records = podsearch.Simulation(a, backend="cpu").run(6)
    for r in records:
        assert all(x["busy"] == r["time"] for x in r["robots"] if x["goal"] is not None)
    with pytest.raises(ValueError, match=r"field `search.iterations`: must be an integer, got `True`"):
        sc.replace(iterations=True)
    assert sc.replace(iterations=np.int64(5)).params["iterations"] == 5
