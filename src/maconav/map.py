"""GeoTopoMap: the paper's geometric + topological map M_t = (G_t, T_t) (§3.2.4).

Positions live in the robot's odometry frame and snap to a lattice of unit step δ.
Every lattice point that is mentioned gets a stable vertex id (0, 1, 2, … in order of
first registration). The geometric map is the pose history plus the vertices,
G_t = {p_0..p_t} ∪ V_t; the topological map is an undirected graph over the vertices,
kept as an adjacency dictionary Adj[v] = [...], with blocked edges remembered so that
later observations do not re-open them. Landmark sightings are stored on vertices.

For planners that search the map every step, two tables are kept up to date as the map
grows rather than recomputed: each vertex's registered lattice neighbour per heading
(:meth:`GeoTopoMap.ahead`) and the vertex a MoveForward reaches per heading
(:meth:`GeoTopoMap.forward_table`); the frontier set is re-evaluated only around the
vertices that changed.

The paper's worked example (pose (2, 1, 90°), δ = 1):

>>> import math
>>> from maconav.types import Pose
>>> m = GeoTopoMap(step=1.0)
>>> pose = Pose(x=2, y=1, theta=math.radians(90))
>>> [(d.value, c) for d, c in m.candidates(pose).items()]
[('front', (2.0, 2.0)), ('right', (3.0, 1.0)), ('back', (2.0, 0.0)), ('left', (1.0, 1.0))]
>>> m.add_pose(pose), m.add_pose(Pose(x=2, y=2, theta=math.radians(90)))
(0, 1)
>>> m.adjacency
{0: [1], 1: [0]}
>>> m.shortest_path(1, 0)
[1, 0]
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator, Sequence
from enum import Enum
from typing import TYPE_CHECKING, Any

from maconav.types import Action, Direction, MapStats, Model, Pose

if TYPE_CHECKING:
    import networkx

_OFFSETS: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (-1, 0), (0, -1))
_NONE4: tuple[None, None, None, None] = (None, None, None, None)


class CellStatus(str, Enum):
    """What is known about a lattice point."""

    UNKNOWN = "unknown"
    FREE = "free"
    OCCUPIED = "occupied"
    PASSABLE = "passable"  # e.g. a closed door: blocks sight, can be driven through


_OPEN = frozenset({CellStatus.FREE, CellStatus.PASSABLE})
_STATUS_COLORS = {
    CellStatus.UNKNOWN: "lightgrey",
    CellStatus.FREE: "tab:green",
    CellStatus.OCCUPIED: "black",
    CellStatus.PASSABLE: "tab:orange",
}


class LandmarkSighting(Model):
    """A landmark seen at a vertex; ``t`` is the last time step it was seen."""

    vertex: int
    label: str
    color: str | None = None
    state: str | None = None
    t: int

    def phrase(self) -> str:
        """E.g. ``"locked red door"`` or ``"blue ball"``."""
        return " ".join(w for w in (self.state, self.color, self.label) if w)


def _clean(value: float) -> float:
    """Round away float noise (1e-9) and normalise -0.0 to 0.0."""
    return round(value, 9) + 0.0


def _edge(a: int, b: int) -> tuple[int, int]:
    return (a, b) if a < b else (b, a)


#: Lattice step per odometry heading index (0 = +x, 1 = +y, 2 = −x, 3 = −y), the order
#: of ``Pose.heading_index`` (counter-clockwise).
HEADINGS: tuple[tuple[int, int], ...] = ((1, 0), (0, 1), (-1, 0), (0, -1))


def turn_towards(heading: int, wanted: int) -> Action:
    """The action that brings heading index ``heading`` to ``wanted`` (left when it is
    behind); MoveForward when it is there already.

    >>> [turn_towards(0, wanted).value for wanted in (1, 3, 0)]
    ['TurnLeft', 'TurnRight', 'MoveForward']
    """
    if wanted == heading:
        return Action.MOVE_FORWARD
    return Action.TURN_RIGHT if wanted == (heading - 1) % 4 else Action.TURN_LEFT


def snap(x: float, y: float, step: float) -> tuple[int, int]:
    """Lattice indices of the point nearest (x, y) on a lattice of pitch ``step``; halves
    round up (towards +inf)."""
    return (math.floor(round(x / step, 6) + 0.5), math.floor(round(y / step, 6) + 0.5))


class GeoTopoMap:
    """Incremental lattice map with stable vertex ids, BFS paths, frontiers and landmarks."""

    def __init__(self, step: float = 1.0) -> None:
        if not step > 0:
            raise ValueError(f"step must be positive, got {step}")
        self.step: float = step
        self._ids: dict[tuple[int, int], int] = {}
        self._lattice: list[tuple[int, int]] = []
        self._status: list[CellStatus] = []
        self._adj: dict[int, set[int]] = {}
        self._blocked: set[tuple[int, int]] = set()
        self._poses: list[Pose] = []
        self._pose_vertices: list[int] = []
        self._traversed: set[int] = set()
        self._landmarks: dict[tuple[int, str, str | None], LandmarkSighting] = {}
        self._by_vertex: dict[int, set[tuple[int, str, str | None]]] = {}
        # per vertex and heading index: the registered lattice neighbour, and the
        # neighbour across an edge (what a MoveForward reaches)
        self._nbr: list[list[int | None]] = []
        self._fwd: list[list[int | None]] = []
        self._frontier: set[int] = set()
        self._frontier_list: list[int] | None = []
        self._dirty: set[int] = set()
        self._snapped: dict[tuple[float, float], tuple[int, int]] = {}  # snap() memo
        self._edge_count = 0

    # ------------------------------------------------------------------ geometry

    def snap(self, x: float, y: float) -> tuple[int, int]:
        """Lattice indices of the point nearest (x, y); halves round up (towards +inf)."""
        ij = self._snapped.get((x, y))
        if ij is None:
            ij = self._snapped[(x, y)] = snap(x, y, self.step)
        return ij

    def vertex_at(self, x: float, y: float) -> int:
        """Id of the lattice point nearest (x, y), registering it as UNKNOWN if new."""
        return self._register(self.snap(x, y))

    def find_vertex(self, x: float, y: float) -> int | None:
        """Id of the lattice point nearest (x, y), or None if it was never registered."""
        return self._ids.get(self.snap(x, y))

    def vertex_of(self, i: int, j: int) -> int | None:
        """Id of the lattice point with indices (i, j), or None if it was never registered."""
        return self._ids.get((i, j))

    def ahead(self, v: int, heading: int) -> int | None:
        """The registered lattice neighbour of ``v`` one step along heading index
        ``heading`` (0 = +x, 1 = +y, 2 = −x, 3 = −y), whether or not an edge joins them."""
        self.lattice(v)
        return self._nbr[v][heading]

    def forward_table(self) -> Sequence[Sequence[int | None]]:
        """Per vertex, per heading index: the vertex across an edge in that direction
        (where a MoveForward goes), or None. A live view kept up to date as the map
        changes; do not modify it."""
        return self._fwd

    def position(self, v: int) -> tuple[float, float]:
        """Metric position of vertex ``v``."""
        i, j = self.lattice(v)
        return _clean(i * self.step), _clean(j * self.step)

    def lattice(self, v: int) -> tuple[int, int]:
        """Lattice indices of vertex ``v``."""
        if not 0 <= v < len(self._lattice):
            raise KeyError(f"no vertex {v}")
        return self._lattice[v]

    def candidates(self, pose: Pose) -> dict[Direction, tuple[float, float]]:
        """c_i = (x + δ cos(θ − iπ/2), y + δ sin(θ − iπ/2)) for FRONT, RIGHT, BACK, LEFT."""
        out: dict[Direction, tuple[float, float]] = {}
        for direction in Direction:
            yaw = pose.theta + direction.yaw_offset
            out[direction] = (
                _clean(pose.x + self.step * math.cos(yaw)),
                _clean(pose.y + self.step * math.sin(yaw)),
            )
        return out

    def register_candidates(self, pose: Pose) -> dict[Direction, int]:
        """Register the four quadrature candidates as vertices (the paper's v5..v8)."""
        return {d: self.vertex_at(*c) for d, c in self.candidates(pose).items()}

    # ------------------------------------------------------------------ updates

    @property
    def poses(self) -> list[Pose]:
        """The traversed poses p_0..p_t (a copy)."""
        return list(self._poses)

    def add_pose(self, pose: Pose) -> int:
        """Record a traversed pose: its vertex becomes FREE (as ``mark`` does) and the step
        from the previous pose's vertex, if a 4-neighbour, becomes an (un-blocked) edge."""
        v = self.vertex_at(pose.x, pose.y)
        self._traversed.add(v)
        self._open(v, CellStatus.FREE)
        if self._pose_vertices:
            prev = self._pose_vertices[-1]
            if self._are_neighbours(prev, v):
                self.connect(prev, v)
        self._poses.append(pose)
        self._pose_vertices.append(v)
        return v

    def mark(self, x: float, y: float, status: CellStatus) -> int:
        """Record an observation of the lattice point nearest (x, y); returns its id.

        FREE / PASSABLE connect it to every open 4-neighbour whose edge is not blocked;
        OCCUPIED removes its edges, except on traversed vertices, where it is ignored."""
        v = self.vertex_at(x, y)
        if status is self._status[v] and status in _OPEN:
            return v  # seen so before: it is linked to every open, un-blocked neighbour
        if status is CellStatus.OCCUPIED:
            if v not in self._traversed:
                self._set_status(v, status)
                for u in sorted(self._adj.get(v, ())):
                    self._unlink(v, u)
                self._adj.pop(v, None)
        elif status is CellStatus.UNKNOWN:
            raise ValueError("an observation cannot report UNKNOWN")
        else:
            self._open(v, status)
        return v

    def cells(self) -> list[tuple[tuple[int, int], CellStatus]]:
        """Every registered vertex's lattice indices and status, in vertex-id order."""
        return list(zip(self._lattice, self._status, strict=True))

    def status(self, v: int) -> CellStatus:
        """What is known about vertex ``v``."""
        self.lattice(v)
        return self._status[v]

    def connect(self, a: int, b: int) -> None:
        """Add the undirected edge a–b (lifting any block on it)."""
        self._check_pair(a, b)
        self._blocked.discard(_edge(a, b))
        self._link(a, b)
        self._dirty.update((a, b))

    def block(self, a: int, b: int) -> None:
        """Remove the edge a–b and remember it as blocked against later observations."""
        self._check_pair(a, b)
        self._blocked.add(_edge(a, b))
        self._unlink(a, b)
        self._dirty.update((a, b))

    def is_blocked(self, a: int, b: int) -> bool:
        """Whether the edge a–b has been blocked (and not traversed since)."""
        return _edge(a, b) in self._blocked

    # ------------------------------------------------------------------ queries

    def neighbors(self, v: int) -> list[int]:
        """Adj[v], sorted."""
        return sorted(self._adj.get(v, ()))

    @property
    def adjacency(self) -> dict[int, list[int]]:
        """The adjacency dictionary Adj[v] = [...] (a copy, sorted lists, no empty entries)."""
        return {v: sorted(ns) for v, ns in sorted(self._adj.items()) if ns}

    def shortest_path(self, a: int, b: int) -> list[int] | None:
        """BFS path a..b over edges (lowest id first on ties), or None if unreachable."""
        self.lattice(a)
        self.lattice(b)
        parent: dict[int, int] = {a: a}
        queue = deque([a])
        while queue:
            v = queue.popleft()
            if v == b:
                path = [b]
                while path[-1] != a:
                    path.append(parent[path[-1]])
                return path[::-1]
            for u in self.neighbors(v):
                if u not in parent:
                    parent[u] = v
                    queue.append(u)
        return None

    def distances_from(self, a: int) -> dict[int, int]:
        """BFS hop counts from ``a`` to every vertex reachable over edges."""
        self.lattice(a)
        dist = {a: 0}
        queue = deque([a])
        while queue:
            v = queue.popleft()
            for u in self._adj.get(v, ()):
                if u not in dist:
                    dist[u] = dist[v] + 1
                    queue.append(u)
        return dist

    def frontiers(self) -> list[int]:
        """FREE / PASSABLE vertices next to an unregistered or UNKNOWN lattice point whose
        edge is not blocked (a closed door with an unknown far side counts), sorted."""
        if self._dirty:
            for v in self._dirty:
                if self._is_frontier(v):
                    self._frontier.add(v)
                else:
                    self._frontier.discard(v)
            self._dirty.clear()
            self._frontier_list = None
        if self._frontier_list is None:
            self._frontier_list = sorted(self._frontier)
        return list(self._frontier_list)

    # ------------------------------------------------------------------ landmarks

    def add_landmark(
        self, x: float, y: float, label: str, color: str | None, state: str | None, t: int
    ) -> LandmarkSighting:
        """Store a sighting on the vertex of (x, y); a repeat sighting updates t and state."""
        v = self.vertex_at(x, y)
        key = (v, label, color)
        sighting = self._landmarks.get(key)
        if sighting is None:
            sighting = LandmarkSighting(vertex=v, label=label, color=color, state=state, t=t)
            self._landmarks[key] = sighting
            self._by_vertex.setdefault(v, set()).add(key)
        else:
            sighting.state = state
            sighting.t = t
        return sighting

    def landmarks(
        self, label: str | None = None, color: str | None = None
    ) -> list[LandmarkSighting]:
        """Sightings matching label and color (None = any), in vertex-id order."""
        found = [
            s
            for s in self._landmarks.values()
            if (label is None or s.label == label) and (color is None or s.color == color)
        ]
        return sorted(found, key=lambda s: s.vertex)

    def landmarks_at(self, vertex: int) -> list[LandmarkSighting]:
        """Sightings stored on one vertex."""
        keys = self._by_vertex.get(vertex)
        if not keys:
            return []
        return [self._landmarks[key] for key in sorted(keys, key=lambda k: (k[1], k[2] or ""))]

    def remove_landmark(self, vertex: int, label: str, color: str | None) -> None:
        """Forget a sighting (e.g. the landmark was seen to be gone); absent ones are ignored."""
        self._landmarks.pop((vertex, label, color), None)
        self._by_vertex.get(vertex, set()).discard((vertex, label, color))

    def copy(self) -> GeoTopoMap:
        """An independent copy: later updates to either do not reach the other."""
        other = GeoTopoMap(self.step)
        other._ids = dict(self._ids)
        other._lattice = list(self._lattice)
        other._status = list(self._status)
        other._adj = {v: set(ns) for v, ns in self._adj.items()}
        other._blocked = set(self._blocked)
        other._poses = list(self._poses)
        other._pose_vertices = list(self._pose_vertices)
        other._traversed = set(self._traversed)
        other._landmarks = {k: s.model_copy() for k, s in self._landmarks.items()}
        other._by_vertex = {v: set(keys) for v, keys in self._by_vertex.items()}
        other._nbr = [list(ns) for ns in self._nbr]
        other._fwd = [list(ns) for ns in self._fwd]
        other._edge_count = self._edge_count
        other._frontier = set(self._frontier)
        other._frontier_list = None
        other._dirty = set(self._dirty)
        other._snapped = self._snapped  # a memo of a pure function: safe to share
        return other

    # ------------------------------------------------------------------ summaries

    def stats(self) -> MapStats:
        """Counts of vertices, edges, blocked edges, frontiers and landmarks."""
        return MapStats(
            vertices=len(self._lattice),
            edges=self._edge_count,
            blocked_edges=len(self._blocked),
            frontiers=len(self.frontiers()),
            landmarks=len(self._landmarks),
        )

    def to_networkx(self) -> networkx.Graph:
        """An undirected graph with node attrs pos, status, landmarks; blocked edges are in
        ``G.graph["blocked"]`` rather than among the edges, the pose trail in
        ``G.graph["trail"]``. ``networkx.node_link_data`` makes it JSON."""
        import networkx

        graph = networkx.Graph(step=self.step, blocked=sorted(self._blocked),
                               trail=[(p.x, p.y) for p in self._poses])
        phrases: dict[int, list[str]] = {}
        for s in self.landmarks():
            phrases.setdefault(s.vertex, []).append(s.phrase())
        for v in range(len(self._lattice)):
            graph.add_node(
                v,
                pos=self.position(v),
                status=self._status[v].value,
                landmarks=phrases.get(v, []),
            )
        graph.add_edges_from(self._edges())
        return graph

    def plot(self, ax: Any = None) -> Any:
        """Draw the map with :func:`plot_graph`; returns the axes."""
        return plot_graph(self.to_networkx(), ax)

    # ------------------------------------------------------------------ internals

    def _register(self, ij: tuple[int, int]) -> int:
        v = self._ids.get(ij)
        if v is None:
            v = len(self._lattice)
            self._ids[ij] = v
            self._lattice.append(ij)
            self._status.append(CellStatus.UNKNOWN)
            nbr: list[int | None] = [None, None, None, None]
            i, j = ij
            for h, (di, dj) in enumerate(_OFFSETS):
                u = self._ids.get((i + di, j + dj))
                if u is not None:
                    nbr[h] = u
                    self._nbr[u][(h + 2) % 4] = v
                    self._dirty.add(u)
            self._nbr.append(nbr)
            self._fwd.append(list(_NONE4))
        return v

    def _set_status(self, v: int, status: CellStatus) -> None:
        if self._status[v] is not status:
            self._status[v] = status
            self._dirty.add(v)
            self._dirty.update(u for u in self._nbr[v] if u is not None)

    def _is_frontier(self, v: int) -> bool:
        if self._status[v] not in _OPEN:
            return False
        for u in self._nbr[v]:
            if u is None or (
                self._status[u] is CellStatus.UNKNOWN and _edge(u, v) not in self._blocked
            ):
                return True
        return False

    def _link(self, a: int, b: int) -> None:
        self._adj.setdefault(a, set()).add(b)
        self._adj.setdefault(b, set()).add(a)
        h = self._nbr[a].index(b)
        self._edge_count += self._fwd[a][h] is None
        self._fwd[a][h] = b
        self._fwd[b][(h + 2) % 4] = a

    def _unlink(self, a: int, b: int) -> None:
        self._adj.get(a, set()).discard(b)
        self._adj.get(b, set()).discard(a)
        h = self._nbr[a].index(b)
        self._edge_count -= self._fwd[a][h] is not None
        self._fwd[a][h] = None
        self._fwd[b][(h + 2) % 4] = None

    def _open(self, v: int, status: CellStatus) -> None:
        """Set an open status on ``v`` and connect it to its open, un-blocked 4-neighbours."""
        self._set_status(v, status)
        linked = self._fwd[v]
        for h, u in enumerate(self._nbr[v]):
            if u is not None and linked[h] is None and self._status[u] in _OPEN \
                    and _edge(u, v) not in self._blocked:
                self._link(v, u)

    def _are_neighbours(self, a: int, b: int) -> bool:
        (ia, ja), (ib, jb) = self.lattice(a), self.lattice(b)
        return abs(ia - ib) + abs(ja - jb) == 1

    def _check_pair(self, a: int, b: int) -> None:
        if not self._are_neighbours(a, b):
            raise ValueError(f"vertices {a} and {b} are not 4-neighbours on the lattice")

    def _edges(self) -> Iterator[tuple[int, int]]:
        for v, ns in sorted(self._adj.items()):
            for u in sorted(ns):
                if v < u:
                    yield v, u


def plot_graph(graph: Any, ax: Any = None) -> Any:
    """Draw a map graph (:meth:`GeoTopoMap.to_networkx`, or one read back from JSON):
    vertices by status, edges, blocked edges (dashed red), landmarks and the pose trail,
    with matplotlib (optional dependency); returns the axes."""
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots()
    pos = {v: tuple(data["pos"]) for v, data in graph.nodes(data=True)}
    for a, b in graph.edges():
        (xa, ya), (xb, yb) = pos[a], pos[b]
        ax.plot([xa, xb], [ya, yb], color="grey", linewidth=1, zorder=1)
    for a, b in graph.graph.get("blocked", []):
        (xa, ya), (xb, yb) = pos[a], pos[b]
        ax.plot([xa, xb], [ya, yb], color="red", linestyle="--", linewidth=1.5, zorder=2)
    for status in CellStatus:
        points = [pos[v] for v, data in graph.nodes(data=True) if data["status"] == status.value]
        if points:
            xs, ys = zip(*points, strict=True)
            ax.scatter(xs, ys, c=_STATUS_COLORS[status], s=30, zorder=3, label=status.value,
                       edgecolors="none")
    trail = graph.graph.get("trail", [])
    if trail:
        ax.plot([p[0] for p in trail], [p[1] for p in trail], color="tab:blue", linewidth=2,
                alpha=0.6, zorder=4, label="trail")
    for v, data in graph.nodes(data=True):
        for phrase in data.get("landmarks", []):
            ax.annotate(phrase, pos[v], textcoords="offset points", xytext=(4, 4), fontsize=7,
                        zorder=5)
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=7)
    return ax
