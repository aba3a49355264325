"""The generated motion: each batch element's own rows (ragged), and the recorder that fills them.

Elements stop on their own, after 0 to ``max_steps`` steps. The rows are stored element after
element, each element's in time order, so that storage grows with the steps taken, not with B times
the longest element. The padded (B, T, ...) views of earlier versions are computed on demand.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Literal

import torch

from vanet.generation.solver import CODES, Status

#: The recorded quantities, in the order of :class:`Trajectory`'s padded views.
FIELDS = ("s", "theta", "points", "V", "E", "lam", "A", "delta", "targets", "weights")


class Fields(Mapping[str, torch.Tensor]):
    """:attr:`Trajectory.data` over packed rows: each field a view of its columns of the rows.

    A field's view is made when it is first read (one operation, kept), so that a caller who
    reads only θ does not pay for the other nine.

    Args:
        rows: (R, F) the packed rows.
        layout: Each field's shape after R, in the rows' column order (F = Σ their sizes).
    """

    def __init__(self, rows: torch.Tensor, layout: Mapping[str, tuple[int, ...]]):
        self.rows, self.layout = rows, layout
        self._views: dict[str, torch.Tensor] = {}
        self._columns: dict[str, tuple[int, int]] = {}
        at = 0
        for name, shape in layout.items():
            self._columns[name] = (at, at + math.prod(shape))
            at += math.prod(shape)
        if at != rows.shape[-1]:
            raise ValueError(f"rows of {rows.shape[-1]} columns for a layout of {at}")

    def __getitem__(self, name: str) -> torch.Tensor:
        view = self._views.get(name)
        if view is None:
            lo, hi = self._columns[name]  # KeyError for a name that is not a field
            shape = self.layout[name]
            if len(shape) < 2:  # (R,) or (R, k)
                view = self.rows[:, lo] if not shape else self.rows[:, lo:hi]
            else:
                view = self.rows[:, lo:hi].unflatten(1, shape)
            self._views[name] = view
        return view

    def __iter__(self):
        return iter(self.layout)

    def __len__(self) -> int:
        return len(self.layout)

    def __repr__(self) -> str:
        return f"Fields({len(self.rows)} rows: {', '.join(self.layout)})"


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """A generated motion of B batch elements, each with its own number of rows.

    Element b has ``counts[b]`` rows: its initial state and every accepted step's state
    (``steps[b] + 1`` rows), or with ``record: final`` its initial and final state only (one row
    if it took no step). With R = Σ counts rows in all, n subsystems, m joints, l task
    coordinates, ``data`` holds for each name of :data:`FIELDS`:

    - ``s`` (R,): time variable s;
    - ``theta`` (R, m): joint angles [rad] (within the limits (25) by construction);
    - ``points`` (R, n, l): virtual end-points X_v^k [m];
    - ``V`` (R,): Lyapunov function (9) with the plan of the step that starts at the row;
    - ``E`` (R, n): weighted squared errors E^k (7);
    - ``lam`` (R, n): multipliers λ^k;
    - ``A`` (R,): gain factor A; inf where ḡ'p = 0;
    - ``delta`` (R,): |δ|, the norm of the summed steepest-descent vector;
    - ``targets`` (R, n, l): desired points X_v^{k*} of the step that starts at the row [m];
    - ``weights`` (R, n, l): diagonals of W^k of that step.

    The same names as attributes (``traj.theta``, ...) are the padded views (B, T, ...) with T =
    max counts, each element's rows followed by copies of its last row (computed on first use
    and kept: they cost B T rows; :meth:`final` and :meth:`element` do not).

    Attributes:
        data: The rows by name, element after element (from a compiled loop a :class:`Fields`:
            each field a view of the packed rows' columns).
        counts: (B,) rows of each element.
        steps: (B,) accepted steps of each element.
        status: How each element ended.
        arrival: (B,) the first s at which every required point was within the goal tolerance
            (``solver.tol``), nan if never; with ``solver.stop: rest`` the motion goes on from
            there to the flow's rest, with ``goal`` it ends there.
        backend: Which loop computed the motion: ``eager`` or ``compiled``
            (:attr:`~vanet.generation.solver.SolverConfig.backend`); the blocks of
            :meth:`cat` that differ are joined by ``+``.
        backend_reason: Why (one line, for a run's summary).
    """

    data: Mapping[str, torch.Tensor]
    counts: torch.Tensor
    steps: torch.Tensor
    status: tuple[Status, ...]
    arrival: torch.Tensor
    backend: str = "eager"
    backend_reason: str = ""

    @property
    def offsets(self) -> torch.Tensor:
        """(B + 1,) element b's rows are ``data[name][offsets[b] : offsets[b + 1]]``."""
        return torch.cat((self.counts.new_zeros(1), torch.cumsum(self.counts, 0)))

    def final(self, name: str) -> torch.Tensor:
        """(B, ...) each element's last row of ``name`` (one of :data:`FIELDS`)."""
        return self.data[name][torch.cumsum(self.counts, 0) - 1]

    def padded(self, name: str) -> torch.Tensor:
        """(B, T, ...) rows of ``name``, each element's padded with its last row (kept)."""
        cache = self.__dict__.setdefault("_padded", {})
        if name not in cache:
            count = self.counts
            start = self.offsets[:-1]
            j = torch.arange(int(count.max()), device=count.device)
            cache[name] = self.data[name][start[:, None] + torch.minimum(j, count[:, None] - 1)]
        return cache[name]

    s = property(lambda self: self.padded("s"), doc="(B, T) time variable s.")
    theta = property(lambda self: self.padded("theta"), doc="(B, T, m) joint angles [rad].")
    points = property(lambda self: self.padded("points"), doc="(B, T, n, l) X_v^k [m].")
    V = property(lambda self: self.padded("V"), doc="(B, T) Lyapunov function (9).")
    E = property(lambda self: self.padded("E"), doc="(B, T, n) weighted errors E^k (7).")
    lam = property(lambda self: self.padded("lam"), doc="(B, T, n) multipliers λ^k.")
    A = property(lambda self: self.padded("A"), doc="(B, T) gain factor A.")
    delta = property(lambda self: self.padded("delta"), doc="(B, T) |δ|.")
    targets = property(lambda self: self.padded("targets"), doc="(B, T, n, l) X_v^{k*} [m].")
    weights = property(lambda self: self.padded("weights"), doc="(B, T, n, l) diagonals of W^k.")

    @property
    def error(self) -> torch.Tensor:
        """(B, n) final distance of each point from its target [m]."""
        return (self.final("targets") - self.final("points")).norm(dim=-1)

    @property
    def nbytes(self) -> int:
        """Bytes held by the rows (not counting padded views computed on demand)."""
        return sum(t.numel() * t.element_size() for t in self.data.values())

    def element(self, b: int) -> Trajectory:
        """Batch element ``b`` alone, with its own rows only (B = 1)."""
        lo, hi = (int(v) for v in self.offsets[b : b + 2])
        return Trajectory(
            {k: v[lo:hi] for k, v in self.data.items()},
            self.counts[b : b + 1],
            self.steps[b : b + 1],
            (self.status[b],),
            self.arrival[b : b + 1],
            self.backend,
            self.backend_reason,
        )

    def arrays(self, layout: Literal["padded", "ragged"] = "padded") -> dict[str, object]:
        """The arrays of ``trajectory.npz``: the fields, steps, statuses and backend.

        Every field, ``steps``, ``arrival``, ``status`` as strings and ``backend``
        (:attr:`backend`).

        ``padded``: the (B, T, ...) views. ``ragged``: the rows (R, ...) and ``counts`` (B,).
        ``lam`` is written ``lambda``.
        """
        if layout == "padded":
            out: dict[str, object] = {name: self.padded(name) for name in FIELDS}
        else:
            out = {**self.data, "counts": self.counts}
        out["lambda"] = out.pop("lam")
        out["steps"] = self.steps
        out["arrival"] = self.arrival
        out["status"] = [st.value for st in self.status]
        out["backend"] = self.backend
        return out

    def to(self, device: torch.device | str) -> Trajectory:
        """A copy with every tensor on ``device``."""
        return Trajectory(
            {k: v.to(device) for k, v in self.data.items()},
            self.counts.to(device),
            self.steps.to(device),
            self.status,
            self.arrival.to(device),
            self.backend,
            self.backend_reason,
        )

    @classmethod
    def cat(cls, parts: Sequence[Trajectory]) -> Trajectory:
        """The trajectories of consecutive blocks of a batch as one (their elements in order)."""
        return cls(
            {k: torch.cat([p.data[k] for p in parts]) for k in parts[0].data},
            torch.cat([p.counts for p in parts]),
            torch.cat([p.steps for p in parts]),
            tuple(st for p in parts for st in p.status),
            torch.cat([p.arrival for p in parts]),
            "+".join(dict.fromkeys(p.backend for p in parts)),
            "; ".join(dict.fromkeys(p.backend_reason for p in parts if p.backend_reason)),
        )


class Recorder:
    """Collects rows while the batch runs: every new state (``full``) or the first and last.

    Rows arrive in iteration order for the elements that have a new state; they are packed into
    one preallocated (capacity, F) buffer that doubles when full.

    Args:
        mode: ``full`` or ``final``.
        size: B, the number of batch elements.
    """

    def __init__(self, mode: Literal["full", "final"], size: int):
        self.mode = mode
        self.size = size
        self.shapes: dict[str, tuple[int, ...]] = {}
        self.rows = torch.empty(0)
        self.ids = torch.empty(0, dtype=torch.long)
        self.used = 0
        self.width = 0
        self.count = torch.zeros(size, dtype=torch.long)

    def add(self, ids: torch.Tensor, new: torch.Tensor, row: Mapping[str, torch.Tensor]) -> None:
        """Record ``row`` (each (W, ...)) of elements ``ids`` (W,) where ``new`` (W,) is set."""
        if not self.shapes:
            self.allocate({k: tuple(v.shape[1:]) for k, v in row.items()}, next(iter(row.values())))
        packed = torch.cat([row[k].reshape(len(ids), -1) for k in self.shapes], -1)  # (W, F)
        self.add_packed(ids, new, packed)

    def add_packed(self, ids: torch.Tensor, new: torch.Tensor, packed: torch.Tensor) -> None:
        """Record rows already packed (W, F) in the order of :attr:`shapes` (see :meth:`add`)."""
        packed, ids = packed[new], ids[new]
        if self.mode == "full":
            end = self.used + len(ids)
            if end > len(self.rows):
                more = max(end, 2 * len(self.rows)) - self.used
                self.rows = torch.cat(
                    (self.rows[: self.used], self.rows.new_empty(more, self.width))
                )
                self.ids = torch.cat((self.ids[: self.used], self.ids.new_empty(more)))
            self.rows[self.used : end] = packed
            self.ids[self.used : end] = ids
            self.used = end
        else:  # the first row of each element, then its last
            slot = (self.count.index_select(0, ids) > 0).long()
            self.rows.view(self.size, 2, -1)[ids, slot] = packed
            self.count.index_add_(0, ids, torch.ones_like(ids))

    def allocate(self, shapes: Mapping[str, tuple[int, ...]], like: torch.Tensor) -> None:
        """Buffers for rows of these fields (their shapes) in ``like``'s dtype and device.

        There is room for a few rows per element to begin with.
        """
        self.shapes = dict(shapes)
        self.width = sum(math.prod(s) for s in self.shapes.values())
        rows = 2 * self.size if self.mode == "final" else 8 * self.size
        self.rows = like.new_empty(rows, self.width)
        self.ids = torch.empty(rows, dtype=torch.long, device=like.device)
        self.count = self.count.to(like.device)

    def trajectory(
        self,
        steps: torch.Tensor,
        codes: torch.Tensor,
        arrival: torch.Tensor,
        backend: str = "eager",
        reason: str = "",
    ) -> Trajectory:
        """The rows so far as a :class:`Trajectory` computed by ``backend`` (for ``reason``).

        Its elements end with the status codes ``codes``; ``arrival`` (B,): each element's first
        s with every required point within the goal tolerance.
        """
        status = tuple(CODES[c] for c in codes.tolist())
        steps = steps.clone()  # ordinary tensors, also after a loop in inference mode
        arrival = arrival.clone()
        if self.mode == "full":
            ids = self.ids[: self.used]
            order = torch.sort(ids, stable=True).indices  # by element, in time
            counts = torch.bincount(ids, minlength=self.size)
            take = lambda block: block[: self.used][order]  # noqa: E731
        else:
            counts = self.count.clamp_max(2)
            keep = (torch.arange(2, device=counts.device) < counts[:, None]).flatten()
            take = lambda block: block[keep]  # noqa: E731
        data, at = {}, 0
        for name, shape in self.shapes.items():
            width = math.prod(shape)
            data[name] = take(self.rows[:, at : at + width]).reshape(-1, *shape)
            at += width
        return Trajectory(data, counts, steps, status, arrival, backend, reason)
