"""Tests for maconav.map.GeoTopoMap (paper §3.2.4)."""

from __future__ import annotations

import doctest
import math

import networkx as nx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import maconav.map
from maconav.map import CellStatus, GeoTopoMap, LandmarkSighting
from maconav.types import Direction, MapStats, Pose

FREE, OCC, PASS = CellStatus.FREE, CellStatus.OCCUPIED, CellStatus.PASSABLE


def deg(x: float, y: float, degrees: float) -> Pose:
    return Pose(x=x, y=y, theta=math.radians(degrees))


def build(rows: list[str]) -> tuple[GeoTopoMap, dict[str, int]]:
    """A map from ASCII art (x = column, y = row): '#' occupied, 'D' passable, other free;
    letters other than D are returned as named vertices."""
    m = GeoTopoMap()
    named: dict[str, int] = {}
    for y, row in enumerate(rows):
        for x, ch in enumerate(row):
            status = OCC if ch == "#" else PASS if ch == "D" else FREE
            v = m.mark(x, y, status)
            if ch.isalpha() and ch != "D":
                named[ch] = v
    return m, named


def test_module_doctest() -> None:
    result = doctest.testmod(maconav.map)
    assert result.attempted > 0 and result.failed == 0


# --------------------------------------------------------------------------- geometry


def test_paper_worked_example_candidates() -> None:
    m = GeoTopoMap(step=1.0)
    got = m.candidates(deg(2, 1, 90))
    assert list(got) == [Direction.FRONT, Direction.RIGHT, Direction.BACK, Direction.LEFT]
    assert got == {
        Direction.FRONT: (2, 2),
        Direction.RIGHT: (3, 1),
        Direction.BACK: (2, 0),
        Direction.LEFT: (1, 1),
    }


def test_paper_worked_example_ids_v5_to_v8() -> None:
    m = GeoTopoMap(step=1.0)
    assert [m.vertex_at(x, y) for x, y in [(0, 0), (1, 0), (0, 1), (0, 2)]] == [0, 1, 2, 3]
    pose = deg(2, 1, 90)
    assert m.add_pose(pose) == 4
    ids = m.register_candidates(pose)
    assert ids == {Direction.FRONT: 5, Direction.RIGHT: 6, Direction.BACK: 7, Direction.LEFT: 8}
    assert [m.position(ids[d]) for d in Direction] == [(2, 2), (3, 1), (2, 0), (1, 1)]
    assert all(m.status(v) is CellStatus.UNKNOWN for v in ids.values())
    # re-registration is stable, also from a slightly noisy pose
    assert m.register_candidates(deg(2.0000001, 0.9999999, 90.00001)) == ids
    # from (2, 2) facing +x, the right candidate is the old pose (2, 1): only new points
    # get fresh ids, in front, right, back, left order
    more = m.register_candidates(deg(2, 2, 0))
    assert more == {Direction.FRONT: 9, Direction.RIGHT: 4, Direction.BACK: 10, Direction.LEFT: 11}
    assert [m.position(v) for v in (9, 10, 11)] == [(3, 2), (1, 2), (2, 3)]
    assert m.stats().vertices == 12


def test_candidates_quarter_metre_and_no_negative_zero() -> None:
    m = GeoTopoMap(step=0.25)
    got = m.candidates(deg(0.5, 0.25, 180))
    assert got == {
        Direction.FRONT: (0.25, 0.25),
        Direction.RIGHT: (0.5, 0.5),
        Direction.BACK: (0.75, 0.25),
        Direction.LEFT: (0.5, 0.0),
    }
    zeros = [c for xy in GeoTopoMap().candidates(deg(0, 0, 90)).values() for c in xy if c == 0]
    assert zeros and all(math.copysign(1.0, z) == 1.0 for z in zeros)


def test_snap_quarter_metre_lattice_and_float_noise() -> None:
    m = GeoTopoMap(step=0.25)
    assert m.snap(0.49, -0.26) == (2, -1)
    assert m.snap(0.3749, 0.0) == (1, 0)
    assert m.snap(0.3751, 0.0) == (2, 0)
    assert m.snap(0.125, -0.125) == (1, 0)  # halves round up
    assert GeoTopoMap(step=1.0).snap(1.9999999, -2.0000001) == (2, -2)
    assert GeoTopoMap(step=0.1).snap(0.7, 0.3) == (7, 3)  # 0.7 / 0.1 = 6.999999999999999
    v = m.vertex_at(0.5, 0.5)
    assert m.vertex_at(0.52, 0.49) == v
    assert m.lattice(v) == (2, 2) and m.position(v) == (0.5, 0.5)
    fine = GeoTopoMap(step=0.1)
    assert fine.position(fine.vertex_at(0.3, 0)) == (0.3, 0.0)  # not 0.30000000000000004


def test_step_must_be_positive() -> None:
    with pytest.raises(ValueError):
        GeoTopoMap(step=0)


def test_ids_stable_and_find_vertex_never_registers() -> None:
    m = GeoTopoMap()
    assert m.find_vertex(3, 4) is None
    assert m.stats().vertices == 0
    points = [(3, 4), (0, 0), (-1, 2), (3, 4.2), (0.1, -0.1), (5, 5)]
    assert [m.vertex_at(x, y) for x, y in points] == [0, 1, 2, 0, 1, 3]
    assert m.find_vertex(2.9, 4.4) == 0
    m.mark(-1, 2, OCC)
    m.mark(3, 4, FREE)
    assert [m.vertex_at(x, y) for x, y in points] == [0, 1, 2, 0, 1, 3]
    assert m.status(3) is CellStatus.UNKNOWN
    with pytest.raises(KeyError):
        m.status(4)
    with pytest.raises(KeyError):
        m.position(-1)


# --------------------------------------------------------------------------- updates


def test_add_pose_edges_and_history() -> None:
    m = GeoTopoMap()
    trail = [deg(0, 0, 0), deg(1, 0, 0), deg(1, 0, 90), deg(1, 1, 90), deg(5, 5, 90)]
    ids = [m.add_pose(p) for p in trail]
    assert ids == [0, 1, 1, 2, 3]
    assert m.poses == trail
    m.poses.append(deg(9, 9, 0))
    assert len(m.poses) == 5  # a copy
    assert m.adjacency == {0: [1], 1: [0, 2], 2: [1]}  # the jump to (5, 5) adds no edge
    assert all(m.status(v) is FREE for v in ids)


def test_mark_connectivity() -> None:
    m = GeoTopoMap()
    a = m.mark(0, 0, FREE)
    b = m.mark(1, 0, FREE)
    door = m.mark(2, 0, PASS)
    wall = m.mark(1, 1, OCC)
    m.mark(3, 3, FREE)  # isolated
    assert m.neighbors(b) == [a, door]
    assert m.neighbors(wall) == []
    assert m.neighbors(m.vertex_at(3, 3)) == []
    m.vertex_at(0, 1)  # registered but unknown: not connected
    assert m.neighbors(a) == [b]
    assert m.mark(1, 1, FREE) == wall  # re-observed as free (earlier sighting was noise)
    assert m.neighbors(wall) == [b]
    assert m.mark(1, 0, OCC) == b
    assert m.status(b) is OCC
    assert m.neighbors(b) == [] and m.neighbors(a) == [] and m.neighbors(door) == []
    assert m.stats().edges == 0
    with pytest.raises(ValueError):
        m.mark(0, 0, CellStatus.UNKNOWN)


def test_traversed_vertex_is_never_downgraded_to_occupied() -> None:
    m = GeoTopoMap()
    a = m.add_pose(deg(0, 0, 0))
    b = m.add_pose(deg(1, 0, 0))
    c = m.mark(2, 0, FREE)
    assert m.mark(0, 0, OCC) == a
    assert m.status(a) is FREE and m.neighbors(a) == [b]
    m.mark(1, 0, PASS)  # a door that swung shut behind us: allowed
    assert m.status(b) is PASS and m.neighbors(b) == [a, c]
    m.mark(2, 0, OCC)  # never traversed: downgraded
    assert m.status(c) is OCC and m.neighbors(b) == [a]


def test_add_pose_marks_free_and_joins_known_free_neighbours() -> None:
    m = GeoTopoMap()
    side = m.mark(0, 1, FREE)
    v = m.add_pose(deg(0, 0, 0))
    assert m.neighbors(v) == [side]


def test_connect_validation() -> None:
    m = GeoTopoMap()
    a, b, diag, far = (m.vertex_at(x, y) for x, y in [(0, 0), (1, 0), (1, 1), (2, 0)])
    for u, w in [(a, a), (a, diag), (a, far)]:
        with pytest.raises(ValueError):
            m.connect(u, w)
        with pytest.raises(ValueError):
            m.block(u, w)
    m.connect(b, a)
    assert m.adjacency == {a: [b], b: [a]}
    m.connect(a, b)  # idempotent
    assert m.stats().edges == 1


def test_block_persists_against_mark_and_is_lifted_by_traversal() -> None:
    m = GeoTopoMap()
    a = m.mark(0, 0, FREE)
    b = m.mark(1, 0, FREE)
    c = m.mark(0, 1, FREE)
    m.block(b, a)
    assert m.is_blocked(a, b) and m.is_blocked(b, a)
    assert not m.is_blocked(a, c)
    assert m.neighbors(a) == [c] and m.neighbors(b) == []
    m.mark(0, 0, FREE)
    m.mark(1, 0, FREE)
    assert m.neighbors(a) == [c] and m.stats().blocked_edges == 1
    # a block on a not-yet-seen pair also holds once both are seen
    d = m.vertex_at(1, 1)
    m.block(c, d)
    m.mark(1, 1, FREE)
    assert m.neighbors(d) == [b] and m.stats().blocked_edges == 2
    # traversal proves the edge: it comes back and the block is lifted
    m.add_pose(deg(0, 0, 0))
    m.add_pose(deg(1, 0, 0))
    assert m.neighbors(a) == [b, c] and not m.is_blocked(a, b)
    assert m.stats().blocked_edges == 1


# --------------------------------------------------------------------------- search


MAZE = [
    "S..#G",
    "##.#.",
    "x....",
]


def test_bfs_shortest_path_in_maze() -> None:
    m, n = build(MAZE)
    path = m.shortest_path(n["S"], n["G"])
    assert path is not None
    assert [m.position(v) for v in path] == [
        (0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (3, 2), (4, 2), (4, 1), (4, 0),
    ]  # fmt: skip
    assert m.shortest_path(n["G"], n["S"]) == path[::-1]
    assert m.shortest_path(n["S"], n["S"]) == [n["S"]]
    dist = m.distances_from(n["S"])
    assert dist[n["G"]] == 8 and dist[n["x"]] == 6
    assert len(dist) == sum(ch != "#" for row in MAZE for ch in row)
    # cut the only corridor: unreachable
    m.block(m.vertex_at(2, 1), m.vertex_at(2, 2))
    assert m.shortest_path(n["S"], n["G"]) is None
    assert n["G"] not in m.distances_from(n["S"])
    island = m.mark(10, 10, FREE)
    assert m.shortest_path(n["S"], island) is None
    assert m.distances_from(island) == {island: 0}


def test_bfs_tie_break_is_lowest_id_first() -> None:
    m = GeoTopoMap()
    for x, y in [(0, 0), (1, 0), (0, 1), (1, 1)]:
        m.mark(x, y, FREE)
    assert m.shortest_path(0, 3) == [0, 1, 3]
    assert m.shortest_path(3, 0) == [3, 1, 0]
    m2 = GeoTopoMap()
    for x, y in [(0, 0), (0, 1), (1, 0), (1, 1)]:
        m2.mark(x, y, FREE)
    assert [m2.position(v) for v in m2.shortest_path(0, 3) or []] == [(0, 0), (0, 1), (1, 1)]


def test_frontiers_with_passable_door() -> None:
    m, n = build(
        [
            "#####",
            "#ab.D",
            "#####",
        ]
    )
    door = m.find_vertex(4, 1)
    assert door is not None and m.status(door) is PASS
    # a, b and the gap are walled in; only the door's far side (5, 1) is unregistered
    assert m.frontiers() == [door]
    far = m.vertex_at(5, 1)
    assert m.status(far) is CellStatus.UNKNOWN
    assert m.frontiers() == [door]  # unknown counts like unregistered
    m.block(door, far)
    assert m.frontiers() == []  # a blocked way to the unknown is no frontier
    m.mark(5, 1, FREE)
    assert m.neighbors(far) == []  # still blocked
    assert m.frontiers() == [far]  # its own neighbours are unregistered
    assert n["a"] not in m.frontiers() and m.stats().frontiers == 1


def test_frontiers_ignore_unknown_and_occupied_vertices() -> None:
    m = GeoTopoMap()
    m.vertex_at(0, 0)
    m.mark(5, 5, OCC)
    assert m.frontiers() == []
    v = m.add_pose(deg(2, 2, 0))
    assert m.frontiers() == [v]
    m.register_candidates(deg(2, 2, 0))
    assert m.frontiers() == [v]  # candidates are registered but still unknown


# --------------------------------------------------------------------------- landmarks


def test_landmarks_update_in_place_and_filter() -> None:
    m = GeoTopoMap()
    first = m.add_landmark(3, 1, "ball", "red", None, t=1)
    assert first == LandmarkSighting(vertex=0, label="ball", color="red", state=None, t=1)
    again = m.add_landmark(3.1, 0.9, "ball", "red", "lying", t=5)
    assert again is first and first.t == 5 and first.state == "lying"
    door = m.add_landmark(0, 0, "door", "yellow", "locked", t=2)
    blue = m.add_landmark(3, 1, "ball", "blue", None, t=3)
    key = m.add_landmark(3, 1, "key", None, None, t=4)
    assert len(m.landmarks()) == 4
    assert m.landmarks() == [first, blue, key, door]  # vertex order: (3, 1) is v0
    assert m.landmarks(label="ball") == [first, blue]
    assert m.landmarks(color="red") == [first]
    assert m.landmarks(label="ball", color="green") == []
    assert door.phrase() == "locked yellow door" and key.phrase() == "key"
    m.add_landmark(0, 0, "door", "yellow", "open", t=9)
    assert m.landmarks(label="door")[0].state == "open"
    m.remove_landmark(0, "ball", "red")
    m.remove_landmark(0, "ball", "red")  # absent: ignored
    assert m.landmarks(label="ball") == [blue]
    assert m.stats().landmarks == 3


# --------------------------------------------------------------------------- summaries


def small_map() -> tuple[GeoTopoMap, dict[str, int]]:
    m = GeoTopoMap()
    ids = {
        "a": m.add_pose(deg(0, 0, 0)),
        "b": m.add_pose(deg(1, 0, 0)),
        "door": m.mark(2, 0, PASS),
        "wall": m.mark(0, 1, OCC),
        "up": m.vertex_at(1, 1),
    }
    m.block(ids["b"], ids["up"])
    m.add_landmark(2, 0, "door", "red", "closed", t=3)
    return m, ids


def test_stats_counts() -> None:
    m, _ = small_map()
    # frontiers: a (-1,0 unregistered), b (1,-1 unregistered), door (3,0 unregistered)
    assert m.stats() == MapStats(vertices=5, edges=2, blocked_edges=1, frontiers=3, landmarks=1)
    assert GeoTopoMap().stats() == MapStats(
        vertices=0, edges=0, blocked_edges=0, frontiers=0, landmarks=0
    )


def test_networkx_export_matches_adjacency() -> None:
    m, ids = small_map()
    g = m.to_networkx()
    assert sorted(g.nodes) == list(range(5))
    assert {tuple(sorted(e)) for e in g.edges} == {
        (min(v, u), max(v, u)) for v, ns in m.adjacency.items() for u in ns
    }
    assert g.number_of_edges() == m.stats().edges == 2
    assert g.graph["blocked"] == [(ids["b"], ids["up"])]
    assert not g.has_edge(ids["b"], ids["up"])
    assert g.nodes[ids["door"]] == {
        "pos": (2.0, 0.0),
        "status": "passable",
        "landmarks": ["closed red door"],
    }
    assert g.nodes[ids["wall"]]["status"] == "occupied"
    assert g.nodes[ids["up"]]["landmarks"] == []


def test_adjacency_is_a_copy() -> None:
    m, ids = small_map()
    adj = m.adjacency
    adj[ids["a"]].append(99)
    assert m.neighbors(ids["a"]) == [ids["b"]]


class RecordingAxes:
    """Enough of matplotlib's Axes to check what plot() draws."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple, dict]] = []

    def __getattr__(self, name: str):
        return lambda *args, **kwargs: self.calls.append((name, args, kwargs))


def test_plot_draws_edges_blocked_landmarks_and_trail() -> None:
    m, _ = small_map()
    ax = RecordingAxes()
    assert m.plot(ax) is ax
    lines = [c for c in ax.calls if c[0] == "plot"]
    dashed = [c for c in lines if c[2].get("linestyle") == "--"]
    assert len(dashed) == 1 and dashed[0][2]["color"] == "red"
    assert dashed[0][1] == ([1.0, 1.0], [0.0, 1.0])
    assert sum(c[2].get("color") == "grey" for c in lines) == 2
    assert any(c[2].get("label") == "trail" for c in lines)
    labels = {c[2]["label"] for c in ax.calls if c[0] == "scatter"}
    assert labels == {"free", "passable", "occupied", "unknown"}
    assert [c[1][0] for c in ax.calls if c[0] == "annotate"] == ["closed red door"]


def test_plot_with_matplotlib() -> None:
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    m, _ = small_map()
    ax = m.plot()
    assert len(ax.lines) == 4  # 2 edges, 1 blocked, 1 trail


# --------------------------------------------------------------------------- property


@st.composite
def lattice_worlds(draw: st.DrawFn) -> tuple[int, int, list[tuple[int, int]], list, list]:
    w = draw(st.integers(1, 6))
    h = draw(st.integers(1, 6))
    cells = [(x, y) for x in range(w) for y in range(h)]
    free = draw(st.lists(st.sampled_from(cells), unique=True))
    pairs = [((x, y), (x + 1, y)) for x, y in cells if x + 1 < w]
    pairs += [((x, y), (x, y + 1)) for x, y in cells if y + 1 < h]
    early = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=6)) if pairs else []
    late = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=6)) if pairs else []
    return w, h, free, early, late


@settings(max_examples=150, deadline=None)
@given(world=lattice_worlds(), data=st.data())
def test_bfs_matches_networkx(world: tuple, data: st.DataObject) -> None:
    w, h, free, early, late = world
    m = GeoTopoMap(step=0.5)

    def vid(c: tuple[int, int]) -> int:
        return m.vertex_at(c[0] * 0.5, c[1] * 0.5)

    for p, q in early:  # blocked before being seen: must hold
        m.block(vid(p), vid(q))
    for x in range(w):
        for y in range(h):
            if (x, y) not in free:
                m.mark(x * 0.5, y * 0.5, OCC)
    for c in free:
        m.mark(c[0] * 0.5, c[1] * 0.5, FREE)
    for p, q in late:
        m.block(vid(p), vid(q))

    blocked = {frozenset(pq) for pq in early + late}
    ref = nx.Graph()
    ref.add_nodes_from(vid(c) for c in free)
    for c in free:
        for d in [(c[0] + 1, c[1]), (c[0], c[1] + 1)]:
            if d in free and frozenset((c, d)) not in blocked:
                ref.add_edge(vid(c), vid(d))

    assert {frozenset(e) for e in m.to_networkx().edges} == {frozenset(e) for e in ref.edges}
    if not free:
        return
    a = vid(data.draw(st.sampled_from(free)))
    b = vid(data.draw(st.sampled_from(free)))
    path = m.shortest_path(a, b)
    if nx.has_path(ref, a, b):
        assert path is not None and path[0] == a and path[-1] == b
        assert len(path) - 1 == nx.shortest_path_length(ref, a, b)
        assert all(ref.has_edge(u, v) for u, v in zip(path, path[1:], strict=False))
    else:
        assert path is None
    assert m.distances_from(a) == nx.single_source_shortest_path_length(ref, a)


def _brute_frontiers(m: GeoTopoMap) -> list[int]:
    """Frontiers by definition, from the cells alone."""
    cells = dict(m.cells())
    ids = {ij: v for v, (ij, _) in enumerate(m.cells())}
    out = []
    for v, ((i, j), status) in enumerate(m.cells()):
        if status not in (FREE, PASS):
            continue
        for di, dj in maconav.map.HEADINGS:
            u = ids.get((i + di, j + dj))
            if u is None or (cells[(i + di, j + dj)] is CellStatus.UNKNOWN
                             and not m.is_blocked(u, v)):
                out.append(v)
                break
    return out


_OPS = st.lists(st.tuples(st.sampled_from(["free", "door", "occupied", "pose", "block"]),
                          st.integers(0, 2), st.integers(0, 2), st.integers(0, 3)),
                max_size=60)


@settings(max_examples=300, deadline=None)
@given(ops=_OPS)
def test_incremental_tables_and_frontiers_match_their_definitions(ops: list) -> None:
    """After any sequence of observations, poses and blocks, the neighbour and forward
    tables and the frontier set kept incrementally equal what the cells and edges say."""
    m = GeoTopoMap(step=0.5)
    m.add_pose(deg(1.0, 1.0, 0))
    for kind, i, j, h in ops:
        x, y = i * 0.5, j * 0.5
        if kind == "pose":
            m.add_pose(deg(x, y, 90 * h))
        elif kind == "block":
            di, dj = maconav.map.HEADINGS[h]
            m.block(m.vertex_at(x, y), m.vertex_at(x + di * 0.5, y + dj * 0.5))
        else:
            m.mark(x, y, {"free": FREE, "door": PASS, "occupied": OCC}[kind])
        assert m.frontiers() == _brute_frontiers(m)
    adjacency = m.adjacency
    assert m.stats().edges == sum(len(ns) for ns in adjacency.values()) // 2
    table = m.forward_table()
    for v, ((i, j), _) in enumerate(m.cells()):
        for h, (di, dj) in enumerate(maconav.map.HEADINGS):
            u = m.vertex_of(i + di, j + dj)
            assert m.ahead(v, h) == u
            assert table[v][h] == (u if u is not None and u in adjacency.get(v, []) else None)


def test_copy_is_independent() -> None:
    m, _ = small_map()
    c = m.copy()
    assert c.adjacency == m.adjacency and c.frontiers() == m.frontiers()
    assert c.stats() == m.stats()
    c.mark(5.0, 5.0, FREE)
    c.add_pose(deg(1, 1, 90))  # lifts the block b–up in the copy only
    c.add_landmark(2, 0, "door", "red", "open", t=9)  # a repeat sighting: updated in place
    assert m.find_vertex(5.0, 5.0) is None and c.find_vertex(5.0, 5.0) is not None
    assert m.stats() != c.stats() and m.adjacency != c.adjacency
    assert [(s.state, s.t) for s in m.landmarks(label="door")] == [("closed", 3)]
    assert [(s.state, s.t) for s in c.landmarks(label="door")] == [("open", 9)]


def test_blocking_the_last_way_into_the_unknown_ends_a_frontier() -> None:
    m = GeoTopoMap()
    a = m.add_pose(deg(0, 0, 0))
    for x, y in ((1, 0), (-1, 0), (0, -1)):
        m.mark(x, y, OCC)
    up = m.vertex_at(0, 1)
    assert m.frontiers() == [a]
    m.block(a, up)
    assert m.frontiers() == []
    m.connect(a, up)
    assert m.frontiers() == [a]
