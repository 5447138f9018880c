"""Behavioural tests of the Cluster-RTSP building blocks on synthetic data (no robot needed)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ompl_tamp.errors import InvalidInputError, OmplTampError, UnknownNameError
from tasks.rtsp.assignment import AssignmentOptions, assign_configurations, reduction_size, similarity
from tasks.rtsp.clustered_tsp import clustered_tour
from tasks.rtsp.metrics import configuration_distances
from tasks.rtsp.robotsp import layered_graph_assignment, robotsp_sequence
from tasks.rtsp.tsp import euclidean_matrix, path_length, solve_path, two_opt
from tasks.rtsp.tsplib import read_best_known, read_tsplib, tsplib_distances
from tasks.rtsp.xmeans import XMeansOptions, bic, kmeans, xmeans


def _brute_force_path(d: np.ndarray, start: int, end: int) -> float:
    inner = [i for i in range(d.shape[0]) if i not in (start, end)]
    best = math.inf
    for perm in itertools.permutations(inner):
        seq = [start, *perm, end]
        best = min(best, path_length(d, seq))
    return best


# ---------------------------------------------------------------- TSP solvers


@settings(max_examples=25, deadline=None)
@given(n=st.integers(4, 40), seed=st.integers(0, 10_000), closed=st.booleans())
def test_two_opt_never_lengthens_and_keeps_endpoints(n: int, seed: int, closed: bool) -> None:
    rng = np.random.default_rng(seed)
    d = euclidean_matrix(rng.random((n, 2)))
    inner = rng.permutation(np.arange(1, n - (0 if closed else 1)))
    path = np.concatenate(([0], inner, [0 if closed else n - 1]))
    out = two_opt(d, path)
    assert path_length(d, out) <= path_length(d, path) + 1e-12
    assert out[0] == path[0] and out[-1] == path[-1]
    assert sorted(out.tolist()) == sorted(path.tolist())


@pytest.mark.parametrize("solver", ["2opt", "lkh", "nn"])
def test_solve_path_conventions(solver: str) -> None:
    rng = np.random.default_rng(3)
    d = euclidean_matrix(rng.random((30, 2)))
    nodes = np.arange(5, 25)
    closed = solve_path(d, nodes, start=7, end=7, solver=solver)
    assert closed[0] == 7 and closed[-1] == 7 and sorted(closed[:-1].tolist()) == nodes.tolist()
    opened = solve_path(d, nodes, start=7, end=20, solver=solver)
    assert opened[0] == 7 and opened[-1] == 20 and sorted(opened.tolist()) == nodes.tolist()
    free = solve_path(d, nodes, start=7, end=None, solver=solver)
    assert free[0] == 7 and sorted(free.tolist()) == nodes.tolist()


def test_lkh_fixed_endpoints_optimal_on_small_instances() -> None:
    rng = np.random.default_rng(11)
    for _ in range(3):
        d = euclidean_matrix(rng.random((8, 2)))
        p = solve_path(d, start=0, end=5, solver="lkh", seed=1)
        assert p[0] == 0 and p[-1] == 5
        assert path_length(d, p) == pytest.approx(_brute_force_path(d, 0, 5), rel=1e-4)


def test_lkh_beats_or_matches_two_opt() -> None:
    rng = np.random.default_rng(5)
    d = euclidean_matrix(rng.random((150, 2)))
    a = path_length(d, solve_path(d, start=0, end=0, solver="2opt"))
    b = path_length(d, solve_path(d, start=0, end=0, solver="lkh"))
    assert b <= a + 1e-9


def test_tsp_bad_inputs() -> None:
    with pytest.raises(UnknownNameError):
        solve_path(np.zeros((4, 4)), solver="simplex")
    asym = np.ones((4, 4))
    asym[0, 1] = 5.0
    with pytest.raises(InvalidInputError, match="symmetric"):
        solve_path(asym)
    nan = np.ones((4, 4))
    nan[1, 2] = nan[2, 1] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        solve_path(nan)
    with pytest.raises(InvalidInputError, match="start"):
        solve_path(np.ones((4, 4)) - np.eye(4), nodes=[1, 2, 3], start=0)


# ---------------------------------------------------------------- TSPLIB reader


def test_tsplib_rounding_rules() -> None:
    c = np.array([[0.0, 0.0], [3.0, 4.4], [1.0, 1.0]])
    euc = tsplib_distances(c, "EUC_2D")
    assert euc[0, 1] == 5.0 and euc[0, 2] == 1.0  # nint(5.06) = 5, nint(1.414) = 1
    assert tsplib_distances(c, "CEIL_2D")[0, 1] == 6.0
    att = tsplib_distances(np.array([[0.0, 0.0], [30.0, 40.0]]), "ATT")  # r = sqrt(250) = 15.81 -> 16
    assert att[0, 1] == 16.0
    geo = tsplib_distances(np.array([[0.0, 0.0], [0.0, 1.0]]), "GEO")  # 1 degree of longitude on the equator
    assert geo[0, 1] == math.floor(6378.388 * math.pi / 180.0 + 1.0)


def test_tsplib_reader_and_best_known(tmp_path: Path) -> None:
    f = tmp_path / "sq4.tsp"
    f.write_text(
        "NAME : sq4\nTYPE : TSP\nDIMENSION : 4\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n"
        "1 0 0\n2 10 0\n3 10 10\n4 0 10\nEOF\n"
    )
    inst = read_tsplib(f)
    assert inst.dimension == 4 and inst.distances[0, 2] == 14.0
    e = tmp_path / "ex.tsp"
    e.write_text(
        "NAME: ex\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: UPPER_ROW\n"
        "EDGE_WEIGHT_SECTION\n1 2\n3\nEOF\n"
    )
    m = read_tsplib(e).distances
    assert m[0, 1] == 1 and m[0, 2] == 2 and m[1, 2] == 3 and m[2, 1] == 3
    b = tmp_path / "best.txt"
    b.write_text("sq4 : 40\ndsj1000 : 18660188 (CEIL_2D)\n")
    assert read_best_known(b) == {"sq4": 40.0, "dsj1000": 18660188.0}
    bad = tmp_path / "bad.tsp"
    bad.write_text("NAME : bad\nTYPE : TSP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n1 0 0\nEOF\n")
    with pytest.raises(InvalidInputError):
        read_tsplib(bad)


@pytest.mark.shared_data("tsplib")
def test_lkh_reaches_best_known_on_eil51() -> None:
    from robots.shared_data import find_dataset

    TSPLIB = find_dataset("tsplib")
    inst = read_tsplib(TSPLIB / "eil51.tsp")
    best = read_best_known(TSPLIB / "best_known.txt")["eil51"]
    tour = solve_path(inst.distances, start=0, end=0, solver="lkh", seed=0)
    assert path_length(inst.distances, tour) == best
    two = path_length(inst.distances, solve_path(inst.distances, start=0, end=0, solver="2opt"))
    assert best <= two <= 1.15 * best


# ---------------------------------------------------------------- X-means and BIC


def test_bic_matches_hand_computation() -> None:
    x = np.array([[0.0], [2.0], [10.0], [12.0]])
    # sigma^2 = 4/(4-2) = 2; each cluster: -log(2pi) - log 2 - 0 + 2 log 2 - 2 log 4; h = 4
    expected = 2 * (-math.log(2 * math.pi) - math.log(2) + 2 * math.log(2) - 2 * math.log(4)) - 2 * math.log(4)
    assert bic(x, np.array([0, 0, 1, 1]), np.array([[1.0], [11.0]])) == pytest.approx(expected, abs=1e-12)
    y = np.array([[0.0], [2.0], [4.0]])
    # sigma^2 = 8/2 = 4; l = -1.5 log 2pi - 1.5 log 4 - 1 + 3 log 3 - 3 log 3; h = 2
    expected1 = -1.5 * math.log(2 * math.pi) - 1.5 * math.log(4) - 1.0 - math.log(3)
    assert bic(y, np.zeros(3, dtype=np.intp), np.array([[2.0]])) == pytest.approx(expected1, abs=1e-12)
    assert bic(y[:1], np.zeros(1, dtype=np.intp), y[:1]) == -math.inf


_READINGS = {
    "eq6.7": {"variance": "eq6.7", "split": "2means", "penalty": "total"},
    "author": {"variance": "distance_sum", "split": "farthest", "penalty": "total"},
    "author-pc": {"variance": "distance_sum", "split": "farthest", "penalty": "per_cluster"},
}


def test_bic_distance_sum_reading_by_hand() -> None:
    x = np.array([[0.0, 0.0], [3.0, 4.0], [10.0, 0.0], [10.0, 2.0]])
    labels, centres = np.array([0, 0, 1, 1]), np.array([[1.5, 2.0], [10.0, 1.0]])
    s = 2.5 + 2.5 + 1.0 + 1.0  # sum of the (unsquared) distances, not divided by r_n - k
    each = 2 * math.log(2) - 2 * math.log(4) - math.log(2 * math.pi) - 2 * math.log(s) - 0.0
    h = 1 + 2 * 2 + 1
    expected = 2 * each - h / 2 * math.log(4)
    assert bic(x, labels, centres, variance="distance_sum") == pytest.approx(expected, abs=1e-12)


def test_distance_sum_reading_splits_a_continuous_sheet_less() -> None:
    rng = np.random.default_rng(3)
    sheet = np.column_stack([rng.uniform(0, 4, 600), rng.uniform(0, 2, 600), rng.normal(0, 0.05, (600, 4))])
    k = {name: xmeans(sheet, XMeansOptions(k_min=3, k_max=40, **kw)).k for name, kw in _READINGS.items()}  # type: ignore[arg-type]
    assert k["author"] < k["eq6.7"] and k["author-pc"] <= k["author"]
    with pytest.raises(InvalidInputError):
        XMeansOptions(variance="sum")
    with pytest.raises(InvalidInputError):
        XMeansOptions(split="random")


@pytest.mark.parametrize("reading", list(_READINGS))
@pytest.mark.parametrize("k", [2, 4, 7])
def test_xmeans_finds_k_on_separated_blobs(k: int, reading: str) -> None:
    rng = np.random.default_rng(k)
    centres = rng.uniform(-20, 20, (k, 6))
    while np.min(euclidean_matrix(centres) + 1e9 * np.eye(k)) < 8.0:
        centres = rng.uniform(-20, 20, (k, 6))
    x = np.vstack([c + rng.normal(0, 0.4, (120, 6)) for c in centres])
    # k_min 2: from one cluster, the distance-sum readings refuse the first split of 7 blobs (6-D)
    res = xmeans(x, XMeansOptions(k_min=2, k_max=15, seed=0, **_READINGS[reading]))  # type: ignore[arg-type]
    assert res.k == k
    assert res.counts.sum() == x.shape[0]


def test_xmeans_respects_bounds_and_kmeans_fixed_k() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 3))
    assert 3 <= xmeans(x, XMeansOptions(k_min=3, k_max=5)).k <= 5
    assert kmeans(x, 6, seed=1).k == 6
    with pytest.raises(InvalidInputError):
        XMeansOptions(k_min=4, k_max=2)
    with pytest.raises(InvalidInputError):
        xmeans(np.array([[np.nan, 0.0]]))


# ---------------------------------------------------------------- configuration assignment


def test_reduction_size_eq_6_4() -> None:
    assert reduction_size(np.array([1, 2, 5, 12, 13, 96])).tolist() == [1, 1, 2, 2, 3, 5]


@pytest.mark.parametrize("population", ["xmeans", "exact"])
def test_assignment_picks_configuration_nearest_the_population(population: str) -> None:
    rng = np.random.default_rng(7)
    good = rng.normal(0.0, 0.05, (40, 6))
    sets, truth = [], []
    for i in range(40):
        outliers = rng.uniform(1.5, 3.0, (5, 6)) * rng.choice([-1.0, 1.0], (5, 6))
        pos = int(rng.integers(0, 6))
        sets.append(np.insert(outliers, pos, good[i], axis=0))
        truth.append(pos)
    res = assign_configurations(sets, home=np.zeros(6), options=AssignmentOptions(population=population, seed=1))
    assert res.choice.tolist() == truth
    assert np.allclose(res.configurations, good)


def test_assignment_home_bias_and_errors() -> None:
    home = np.array([1.0, 1.0])
    sets = [np.array([[0.0, 0.0], [1.0, 1.1], [3.0, 3.0]]), np.array([[0.9, 1.0], [-1.0, -1.0]])]
    res = assign_configurations(sets, home, options=AssignmentOptions(b_s=0.0, b_0=1.0, population="exact"))
    assert res.choice.tolist() == [1, 0]
    with pytest.raises(InvalidInputError):
        AssignmentOptions(b_s=0.5, b_0=0.6)
    with pytest.raises(InvalidInputError, match="no task point"):
        assign_configurations([], home)
    with pytest.raises(InvalidInputError, match="no IK"):
        assign_configurations([np.zeros((0, 2))], home)


def test_similarity_with_exact_centroids_equals_mean_dissimilarity() -> None:
    rng = np.random.default_rng(2)
    q = rng.normal(size=(50, 4))
    w = rng.uniform(0.5, 2.0, 4)
    labels = rng.integers(0, 3, 50)
    centers = np.vstack([q[labels == c].mean(0) for c in range(3)])
    counts = np.bincount(labels, minlength=3)
    phi = similarity(q[:5], centers, counts, np.zeros(4), w, 1.0, 0.0)
    brute = np.array([np.mean([np.sum(w * (a - b) ** 2) for b in q]) for a in q[:5]])
    # Eq. 6.5 differs from Eq. 6.3 by the within-cluster spread, the same constant for every q
    assert np.allclose(phi - brute, (phi - brute)[0])


# ---------------------------------------------------------------- clustered TSP


@pytest.mark.parametrize("solver", ["2opt", "lkh"])
def test_clustered_tour_visits_every_point_once_from_home(solver: str) -> None:
    rng = np.random.default_rng(4)
    centres = rng.uniform(-5, 5, (5, 6))
    x = np.vstack([np.zeros((1, 6))] + [c + rng.normal(0, 0.3, (25, 6)) for c in centres])
    labels = np.concatenate(([-1], np.repeat(np.arange(5), 25)))
    d = configuration_distances(x)
    tour = clustered_tour(d, labels, home=0, solver=solver)
    assert tour.order[0] == 0 and tour.order[-1] == 0
    assert sorted(tour.order[1:-1].tolist()) == list(range(1, x.shape[0]))
    visited = labels[tour.order[1:-1]]
    changes = np.count_nonzero(np.diff(visited))
    assert changes == 4  # each cluster visited contiguously
    assert tour.length == pytest.approx(path_length(d, tour.order))
    single = clustered_tour(d, np.zeros(x.shape[0], dtype=int), home=0, solver=solver)
    assert sorted(single.order[1:-1].tolist()) == list(range(1, x.shape[0]))


@pytest.mark.parametrize("k", [3, 6])
def test_cluster_order_by_tour_keeps_the_ctsp_and_never_lengthens_it(k: int) -> None:
    """cluster_order="tour" (k = 3: every order tried; k = 6: 2-opt moves on the order): every point once,
    every cluster contiguous, entries and exits by the thesis's rule, and the whole tour never
    longer than with the thesis's closest-pair order (which is among the orders tried); on some
    instance strictly shorter."""
    shorter = 0
    for seed in range(6):
        rng = np.random.default_rng(seed)
        centres = rng.uniform(-4, 4, (k, 4))
        x = np.vstack([np.zeros((1, 4))] + [c + rng.normal(0, 1.0, (8, 4)) for c in centres])
        labels = np.concatenate(([-1], np.repeat(np.arange(k), 8)))
        d = configuration_distances(x)
        thesis = clustered_tour(d, labels, home=0)
        tour = clustered_tour(d, labels, home=0, cluster_order="tour")
        assert tour.order[0] == 0 and tour.order[-1] == 0
        assert sorted(tour.order[1:-1].tolist()) == list(range(1, x.shape[0]))
        assert np.count_nonzero(np.diff(labels[tour.order[1:-1]])) == k - 1
        assert tour.length == pytest.approx(path_length(d, tour.order))
        assert tour.length <= thesis.length + 1e-9
        shorter += tour.length < thesis.length - 1e-9
    assert shorter >= 1
    with pytest.raises(UnknownNameError):
        clustered_tour(configuration_distances(np.zeros((3, 2))), np.array([-1, 0, 1]), home=0, cluster_order="best")


def test_cluster_order_by_tour_with_lkh_solves_each_cluster_optimally() -> None:
    """The cluster-rtsp-t-lkh settings (cluster_order="tour", solver="lkh"): a valid clustered
    tour whose path through each cluster, between the entry and exit it chose, is as short as
    brute force finds (5 nodes per cluster: 3! orders of the inner nodes)."""
    for seed in range(3):
        rng = np.random.default_rng(seed)
        centres = rng.uniform(-4, 4, (4, 4))
        x = np.vstack([np.zeros((1, 4))] + [c + rng.normal(0, 1.0, (5, 4)) for c in centres])
        labels = np.concatenate(([-1], np.repeat(np.arange(4), 5)))
        d = configuration_distances(x)
        tour = clustered_tour(d, labels, home=0, solver="lkh", seed=seed, cluster_order="tour")
        inner = tour.order[1:-1]
        assert tour.order[0] == 0 and tour.order[-1] == 0
        assert sorted(inner.tolist()) == list(range(1, x.shape[0]))
        assert np.count_nonzero(np.diff(labels[inner])) == 3
        for c in range(4):
            seg = inner[labels[inner] == c]
            best = min(path_length(d, np.array([seg[0], *mid, seg[-1]])) for mid in itertools.permutations(seg[1:-1]))
            assert path_length(d, seg) == pytest.approx(best)


def test_clustered_tour_singletons_and_tiny() -> None:
    x = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [5.0, 1.0]])
    d = configuration_distances(x)
    tour = clustered_tour(d, np.array([0, 0, 1, 1]), home=0)
    assert tour.order.tolist()[0] == 0 and sorted(tour.order[1:-1].tolist()) == [1, 2, 3]
    assert clustered_tour(np.zeros((1, 1)), np.zeros(1), home=0).order.tolist() == [0, 0]


# ---------------------------------------------------------------- RoboTSP


def test_layered_graph_is_optimal_against_brute_force() -> None:
    rng = np.random.default_rng(9)
    v = np.array([1.0, 2.0, 0.5])
    for trial in range(5):
        layers = [rng.normal(size=(int(rng.integers(1, 4)), 3)) for _ in range(4)]
        home = rng.normal(size=3)
        choice, cost = layered_graph_assignment(layers, home, v)
        best = math.inf
        for combo in itertools.product(*[range(len(layer)) for layer in layers]):
            seq = np.vstack([home] + [layer[c] for layer, c in zip(layers, combo, strict=True)] + [home])
            best = min(best, float(np.max(np.abs(np.diff(seq, axis=0)) / v, axis=1).sum()))
        assert cost == pytest.approx(best), trial
        seq = np.vstack([home] + [layer[c] for layer, c in zip(layers, choice, strict=True)] + [home])
        assert float(np.max(np.abs(np.diff(seq, axis=0)) / v, axis=1).sum()) == pytest.approx(cost)


def test_robotsp_sequence_visits_all_points() -> None:
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1, 1, (20, 3))
    sets = [rng.normal(size=(int(rng.integers(1, 5)), 6)) for _ in range(20)]
    res = robotsp_sequence(pts, sets, np.zeros(6), np.zeros(3), np.ones(6))
    assert sorted(res.order.tolist()) == list(range(20))
    assert res.configurations.shape == (20, 6)
    for i, c, q in zip(res.order, res.choice, res.configurations, strict=True):
        assert np.array_equal(sets[i][c], q)
    with pytest.raises(OmplTampError):
        robotsp_sequence(pts[:3], sets, np.zeros(6), np.zeros(3), np.ones(6))


# ---------------------------------------------------------------- metrics and refinement


def test_trapezoid_metric_profiles() -> None:
    v, a = np.array([1.0, 2.0]), np.array([1.0, 1.0])
    # joint 0 moves 0.25 rad: triangular (peak speed sqrt(a d) = 0.5 < v): t = 2 sqrt(d / a) = 1
    assert configuration_distances(
        np.zeros(2), np.array([0.25, 0.0]), metric="trapezoid", velocity_limits=v, acceleration_limits=a
    )[0, 0] == pytest.approx(1.0)
    # 4 rad: trapezoidal, t = d / v + v / a = 5
    assert configuration_distances(
        np.zeros(2), np.array([4.0, 0.0]), metric="trapezoid", velocity_limits=v, acceleration_limits=a
    )[0, 0] == pytest.approx(5.0)
    assert (
        configuration_distances(np.ones(2), np.ones(2), metric="trapezoid", velocity_limits=v, acceleration_limits=a)[
            0, 0
        ]
        == 0.0
    )
    with pytest.raises(InvalidInputError):
        configuration_distances(np.zeros(2), np.ones(2), metric="trapezoid", velocity_limits=v)


def test_refinement_never_worsens_the_sequence_cost() -> None:
    from tasks.rtsp.sequencing import SequencingOptions, sequence_configurations, time_metric_cost

    rng = np.random.default_rng(8)
    sets = [rng.normal(0, 1.0, (int(rng.integers(1, 6)), 4)) for _ in range(40)]
    v, a = np.full(4, 1.0), np.full(4, 2.0)
    base = sequence_configurations(
        sets, np.zeros(4), options=SequencingOptions(seed=2), velocity_limits=v, acceleration_limits=a
    )
    ref = sequence_configurations(
        sets, np.zeros(4), options=SequencingOptions(seed=2, refine=True), velocity_limits=v, acceleration_limits=a
    )
    assert np.array_equal(base.order, ref.order)
    assert (
        time_metric_cost(ref.configurations, np.zeros(4), v, a)
        <= time_metric_cost(base.configurations, np.zeros(4), v, a) + 1e-9
    )


def test_collision_aware_sequencing_avoids_blocked_edges() -> None:
    from tasks.rtsp.result import SequenceResult
    from tasks.rtsp.sequencing import SequencingOptions, sequence_configurations

    rng = np.random.default_rng(12)
    sets = [rng.uniform(-1, 1, (1, 2)) for _ in range(40)]

    def valid(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # a wall along x = 0 except near y = 0.9
        crosses = np.sign(a[:, 0]) != np.sign(b[:, 0])
        return ~crosses | ((a[:, 1] > 0.8) & (b[:, 1] > 0.8))

    home = np.array([0.01, 0.9])

    def blocked(res: SequenceResult) -> int:
        q = np.vstack([home[None, :], res.configurations, home[None, :]])
        return int(np.count_nonzero(~valid(q[:-1], q[1:])))

    plain = sequence_configurations(sets, home, options=SequencingOptions(method="tsp"))
    aware = sequence_configurations(
        sets, home, options=SequencingOptions(method="tsp", edge_rounds=4), edge_valid=valid
    )
    assert sorted(aware.order.tolist()) == list(range(40))
    assert blocked(aware) < blocked(plain)


def test_bench_tsplib_script_contract(tmp_path: Path) -> None:
    import importlib.util
    import json

    rng = np.random.default_rng(0)
    coords = rng.integers(0, 1000, (30, 2))
    body = "\n".join(f"{i + 1} {x} {y}" for i, (x, y) in enumerate(coords))
    (tmp_path / "rnd30.tsp").write_text(
        f"NAME : rnd30\nTYPE : TSP\nDIMENSION : 30\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n{body}\nEOF\n"
    )
    inst = read_tsplib(tmp_path / "rnd30.tsp")
    best = path_length(inst.distances, solve_path(inst.distances, start=0, end=0, solver="lkh", lkh_runs=3))
    (tmp_path / "best_known.txt").write_text(f"rnd30 : {best:.0f}\n")
    spec = importlib.util.spec_from_file_location("bench_tsplib", Path(__file__).parents[1] / "scripts/bench_tsplib.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "out.json"
    assert mod.main(["--tsplib", str(tmp_path), "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["instances"]
    assert {r["solver"] for r in rows} == {"2opt", "ctsp-2opt", "lkh", "ctsp-lkh"}
    for r in rows:
        assert {"name", "n", "best_known", "solver", "length", "gap_pct", "time_s"} <= set(r)
        assert r["gap_pct"] >= -1e-9
    from test_bench_scripts import validate_report

    validate_report("bench_tsplib", json.loads(out.read_text()))
