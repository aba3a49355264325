r"""The structurally customised network of Fig. 5(b), eqs. (22)/(23): each point builds on the last.

Layers 1-3 are those of Fig. 5(a) (:class:`~vanet.networks.cumulative.SinusoidalNetwork`). The
points are ordered along the chain, and the output units of point i receive those of point i-1
with the fixed weight 1.0 plus the weighted link terms between the two points:

.. math::

    x_v^i = x_v^{i-1} + w_i \cos φ_i, \qquad y_v^i = y_v^{i-1} + w_i \sin φ_i

(the printed (22)/(23) sum θ_k up to j; the sum runs to i, the link of the term). With points on
joints 2 .. m and the end-effector every link has one weight w_k, shared by point k and all the
points after it: the gradient of E_v = Σ_i E_v^i with respect to w_k collects the errors of every
later point, which is why this network learns faster than Fig. 5(a) (Fig. 6).

Points between joints split a link: from a point at fraction a_0 of link k_0 to the next at a_1 of
link k_1 the terms are (1 - a_0) l_{k_0}, l_k for the links in between and a_1 l_{k_1} (on one
link, (a_1 - a_0) l_k), each with its own weight learning that share of the link.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from vanet.arms.virtual import VirtualPoint
from vanet.networks.cumulative import SinusoidalNetwork, point_tag


def _segments(chain: Sequence[VirtualPoint]) -> list[list[tuple[int, float]]]:
    """The link terms (link, fraction) from each chain point's predecessor (the base first)."""
    segments = []
    k0, a0 = 1, 0.0
    for p in chain:
        if p.link == k0:
            terms = [(k0, p.at - a0)]
        else:
            terms = [(k0, 1.0 - a0)] if a0 < 1.0 else []
            terms += [(k, 1.0) for k in range(k0 + 1, p.link)]
            terms.append((p.link, p.at))
        segments.append(terms)
        k0, a0 = p.link, p.at
    return segments


class RecursiveNetwork(SinusoidalNetwork):
    """Fig. 5(b), eqs. (22)/(23): point i's output is point i-1's plus the link terms between.

    The points may be given in any order; the recursion runs along the chain (duplicates share one
    chain point). Arguments as :class:`~vanet.networks.cumulative.SinusoidalNetwork`.

    Attributes:
        chain: The distinct points in order along the chain.
    """

    kind = "recursive"
    figure = "Fig. 5(b)"
    point_segment: torch.Tensor  # buffers: each point's and each weight's chain segment
    weight_segment: torch.Tensor

    def _wiring(self):
        self.chain = tuple(sorted(set(self.points), key=lambda p: (p.link, p.at)))
        segment, links, fractions, names = [], [], [], []
        for s, terms in enumerate(_segments(self.chain)):
            for k, a in terms:
                segment.append(s)
                links.append(k)
                fractions.append(a)
                names.append(f"{point_tag(self.chain[s], self.n_joints)}/link{k}")
        point_segment = torch.tensor([self.chain.index(p) for p in self.points], dtype=torch.long)
        weight_segment = torch.tensor(segment, dtype=torch.long)
        self.register_buffer("point_segment", point_segment, persistent=False)
        self.register_buffer("weight_segment", weight_segment, persistent=False)
        contributions = (weight_segment[None, :] <= point_segment[:, None]).double()  # (n, n_w)
        return links, fractions, names, contributions

    def forward(self, theta: torch.Tensor) -> torch.Tensor:
        """Eqs. (22)/(23) along the chain: ``(B, m) -> (B, n, 2)`` [m]."""
        terms = self.terms(theta)  # (B, n_w, 2)
        steps = terms.new_zeros(terms.shape[0], len(self.chain), 2)
        steps = steps.index_add(1, self.weight_segment, terms)  # (B, S, 2): point s - point s-1
        chain = torch.cumsum(steps, dim=1)  # the recursion: x^s = x^{s-1} + step_s
        return chain[:, self.point_segment]

    def select(self, indices: Sequence[int]) -> RecursiveNetwork:
        """The subsystems ``indices`` as a recursive network of their own.

        Its chain holds only the selected points; each of its weights is the sum of this network's
        weights on the same link between the same two points, so the outputs are unchanged.
        """
        points = [self.points[i] for i in indices]
        net = RecursiveNetwork(
            points, self.n_joints, self.task_dim, self.init, dtype=self.weight.dtype
        )
        per_link = self.weight.new_zeros(len(self.chain), self.n_joints)  # (S, m)
        per_link.index_put_(
            (self.weight_segment, self.weight_link - 1), self.weight.detach(), accumulate=True
        )
        old = [self.chain.index(p) for p in net.chain]
        starts = [0] + [s + 1 for s in old[:-1]]
        new = [
            per_link[starts[s] : old[s] + 1, k - 1].sum()
            for s, k in zip(net.weight_segment.tolist(), net.weight_link.tolist())
        ]
        with torch.no_grad():
            net.weight.copy_(torch.stack(new))
        return net.requires_grad_(self.weight.requires_grad).train(self.training)  # frozen stays so


__all__ = ["RecursiveNetwork"]
