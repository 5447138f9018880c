"""The alternating sequencer: a valid sequence, never worse than its RoboTSP start."""

from __future__ import annotations

import numpy as np

from tasks.rtsp.sequencing import SequencingOptions, sequence_configurations, time_metric_cost


def _instance(seed: int, n: int = 40, d: int = 6):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-1.0, 1.0, (n, 3))
    # two IK "branches" per point, far apart in joint space, as elbow up/down
    base = rng.uniform(-1.0, 1.0, (n, d))
    ik_sets = [np.vstack([b, b + rng.choice([-2.0, 2.0], d)]) for b in base]
    home = np.zeros(d)
    vel = np.full(d, 1.5)
    acc = np.full(d, 3.0)
    return points, ik_sets, home, vel, acc


def test_alternating_is_a_valid_sequence_no_worse_than_robotsp() -> None:
    for seed in range(3):
        points, ik_sets, home, vel, acc = _instance(seed)
        common = {"points": points, "home_point": np.zeros(3), "velocity_limits": vel, "acceleration_limits": acc}
        robo = sequence_configurations(ik_sets, home, options=SequencingOptions(method="robotsp"), **common)
        alt = sequence_configurations(ik_sets, home, options=SequencingOptions(method="alternating"), **common)
        assert sorted(alt.order.tolist()) == list(range(len(ik_sets)))
        for k, i in enumerate(alt.order):
            assert np.any(np.all(np.isclose(ik_sets[i], alt.configurations[k]), axis=1))
        robo_time = time_metric_cost(robo.configurations, home, vel, acc)
        alt_time = time_metric_cost(alt.configurations, home, vel, acc)
        assert alt_time <= robo_time + 1e-9
        assert alt.cost == np.float64(alt_time) or abs(alt.cost - alt_time) < 1e-9


def test_blocked_moves_are_avoided_when_possible() -> None:
    points, ik_sets, home, vel, acc = _instance(7, n=25)

    def edge_valid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # moves that change the sign of joint 0 "collide"
        return np.sign(a[:, 0]) == np.sign(b[:, 0])

    common = {"points": points, "home_point": np.zeros(3), "velocity_limits": vel, "acceleration_limits": acc}
    opts = SequencingOptions(method="alternating", blocked_move_penalty_s=5.0)
    plain = sequence_configurations(ik_sets, home, options=opts, **common)
    aware = sequence_configurations(ik_sets, home, options=opts, edge_valid=edge_valid, **common)

    def blocked(configs: np.ndarray) -> int:
        chain = np.vstack([home, configs, home])
        return int(np.count_nonzero(~edge_valid(chain[:-1], chain[1:])))

    assert blocked(aware.configurations) <= blocked(plain.configurations)


def test_alternating_from_both_starts_is_no_worse_than_the_clustered_sequence() -> None:
    import pytest

    from ompl_tamp.errors import UnknownNameError

    for seed in range(2):
        points, ik_sets, home, vel, acc = _instance(seed + 10)
        common = {"points": points, "home_point": np.zeros(3), "velocity_limits": vel, "acceleration_limits": acc}
        clustered = sequence_configurations(
            ik_sets, home, options=SequencingOptions(method="cluster-rtsp", metric="trapezoid", refine=True), **common
        )
        robo = sequence_configurations(ik_sets, home, options=SequencingOptions(method="robotsp"), **common)
        alt = sequence_configurations(ik_sets, home, options=SequencingOptions(method="alternating"), **common)
        alt_time = time_metric_cost(alt.configurations, home, vel, acc)
        assert alt_time <= time_metric_cost(clustered.configurations, home, vel, acc) + 1e-9
        assert alt_time <= time_metric_cost(robo.configurations, home, vel, acc) + 1e-9
    with pytest.raises(UnknownNameError, match="robotsp"):
        SequencingOptions(method="alternating", alternating_start="nearest")


def test_blocked_move_penalty_is_calibrated_from_planned_detours() -> None:
    from tasks.rtsp.alternating import _calibrated_penalty

    points, ik_sets, home, vel, acc = _instance(3, n=20)

    def edge_valid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.sign(a[:, 0]) == np.sign(b[:, 0])

    asked: list[int] = []

    def detour_time(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        from tasks.rtsp.metrics import configuration_distances

        asked.append(len(a))
        straight = np.array(
            [
                configuration_distances(x, y, metric="trapezoid", velocity_limits=vel, acceleration_limits=acc)[0, 0]
                for x, y in zip(a, b, strict=True)
            ]
        )
        return straight + 4.0  # every detour costs 4 s more than its straight move

    common = {"points": points, "home_point": np.zeros(3), "velocity_limits": vel, "acceleration_limits": acc}
    robo = sequence_configurations(ik_sets, home, options=SequencingOptions(method="robotsp"), **common)
    opts = SequencingOptions(method="alternating", calibration_moves=5)
    starts = [(robo.order, robo.configurations)]
    assert abs(_calibrated_penalty(starts, home, vel, acc, edge_valid, detour_time, opts) - 4.0) < 1e-9
    assert asked == [5]
    assert _calibrated_penalty(starts, home, vel, acc, edge_valid, None, opts) == opts.blocked_move_penalty_s
    failing = _calibrated_penalty(starts, home, vel, acc, edge_valid, lambda a, b: np.full(len(a), np.nan), opts)
    assert failing == opts.blocked_move_penalty_s
    alt = sequence_configurations(ik_sets, home, options=opts, edge_valid=edge_valid, detour_time=detour_time, **common)
    assert sorted(alt.order.tolist()) == list(range(len(ik_sets)))
