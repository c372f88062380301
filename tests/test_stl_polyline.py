"""stt_env.stl.polyline: a spec on the straight-line path through samples, for all t."""

from __future__ import annotations

import numpy as np

from stt_env import stl
from stt_env.geometry import Box
from stt_env.stl.polyline import polyline_holds

OBS = Box((1.0, 1.0), (2.0, 2.0))
T3 = np.array([0.0, 1.0, 2.0])


def dense(t, y, per=400):
    """The polyline sampled ``per`` times per segment: times (M,), points (M, n)."""
    s = np.linspace(0.0, 1.0, per, endpoint=False)
    ts = np.concatenate([t[k] + s * (t[k + 1] - t[k]) for k in range(len(t) - 1)] + [t[-1:]])
    ys = np.concatenate(
        [y[k] + s[:, None] * (y[k + 1] - y[k]) for k in range(len(t) - 1)] + [y[-1:]]
    )
    return ts, ys


def test_a_corner_cut_between_samples_is_caught_though_the_samples_pass():
    y = np.array([[0.0, 2.5], [2.5, 0.0], [3.0, 0.0]])  # the first segment crosses OBS
    spec = (stl.Avoid(OBS, (0.0, 2.0)),)
    assert stl.verdict(spec, T3, y)
    assert not polyline_holds(spec, T3, y)
    assert not stl.verdict(spec, *dense(T3, y))
    # outside the avoid window the same crossing is allowed
    assert polyline_holds((stl.Avoid(OBS, (1.0, 2.0)),), T3, y)


def test_radius_inflates_avoid_and_a_clear_path_holds():
    y = np.array([[0.0, 0.5], [3.0, 0.5], [3.0, 3.0]])  # 0.5 m below OBS, then 1 m right of it
    spec = (stl.Avoid(OBS, (0.0, 2.0)),)
    assert polyline_holds(spec, T3, y)
    assert polyline_holds(spec, T3, y, r=0.4)
    assert not polyline_holds(spec, T3, y, r=0.6)


def test_stay_in_a_union_of_stones_and_a_gap_between_them():
    stones = (Box((0.0, 0.0), (1.0, 1.0)), Box((0.9, 0.0), (2.0, 1.0)))
    y = np.array([[0.5, 0.5], [1.5, 0.5], [1.8, 0.2]])
    assert polyline_holds((stl.Stay(stones, (0.0, 2.0)),), T3, y)
    apart = (Box((0.0, 0.0), (1.0, 1.0)), Box((1.1, 0.0), (2.0, 1.0)))
    assert stl.verdict((stl.Stay(apart, (0.0, 2.0)),), T3, y)
    assert not polyline_holds((stl.Stay(apart, (0.0, 2.0)),), T3, y)


def test_until_needs_the_door_avoided_up_to_the_key_visit():
    door, key = Box((1.0, -1.0), (1.2, 1.0)), Box((2.0, 2.0), (3.0, 3.0))
    through = np.array([[0.0, 0.0], [2.0, 0.0], [2.5, 2.5]])  # crosses the door between samples
    around = np.array([[0.0, 0.0], [0.0, 2.5], [2.5, 2.5]])
    spec = (stl.AvoidUntil(door, key),)
    assert stl.verdict(spec, T3, through) and not polyline_holds(spec, T3, through)
    assert polyline_holds(spec, T3, around)
    # after the key, the door may be crossed
    after = np.array([[0.0, 0.0], [0.0, 2.5], [2.5, 2.5], [0.0, 0.0]])
    assert polyline_holds(spec, np.arange(4.0), after)


def test_reach_and_either_agree_with_the_samples():
    a, b = Box((2.0, 2.0), (3.0, 3.0)), Box((-3.0, -3.0), (-2.0, -2.0))
    y = np.array([[0.0, 0.0], [2.5, 2.5], [2.6, 2.6]])
    for spec in [
        (stl.Reach((a,), (0.0, 2.0), 1.0),),
        (stl.Reach((a,), (0.0, 0.5)),),
        (stl.Either((stl.Reach((b,), (0.0, 2.0)), stl.Reach((a,), (1.0, 2.0)))),),
    ]:
        assert polyline_holds(spec, T3, y) == stl.verdict(spec, T3, y)
