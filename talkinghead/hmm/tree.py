"""Decision-tree clustering of context-dependent HMM states by the MDL criterion (Young, Odell &
Woodland, HLT 1994; Odell, PhD thesis, Cambridge 1995, ch. 4; Shinoda & Watanabe, J. Acoust.
Soc. Jpn. (E) 21(2), 2000).

**Items.**  Each item is one context (a triphone ``(left, current, right)`` of phone indices) with
the sufficient statistics of the frames it owns: occupancy ``Γ_i``, ``Σ γ o`` and ``Σ γ o²``
``(E,)``.  A cluster ``A`` of items is modelled by one diagonal Gaussian, the ML estimate of its
pooled statistics (variance floored), and its log-likelihood is (Odell 1995, Eq. 4.2)

    L(A) = −½ Γ_A (E (1 + log 2π) + Σ_d log σ²_{A,d}).

**Questions** (:mod:`talkinghead.hmm.questions`) ask whether the left, current or right phone is
in a phonetic class.  The tree grows greedily: a leaf is split by the question of largest gain

    Δ(q) = L(A_yes) + L(A_no) − L(A) − α · (K / 2) · log Γ_root,       K = 2E

— the fall in description length of the MDL criterion (Shinoda & Watanabe 2000, Eq. 12): each
new leaf costs ``K`` parameters at ``½ log Γ_root`` each, ``Γ_root`` being the total occupancy
(the amount of data) and ``α`` a scale factor (1 is the pure MDL criterion; HTS exposes it as
``-m`` with a factor).  A leaf is split only if ``Δ > 0`` and both children hold at least
``min_occupancy``.  Every context — seen in training or not — reaches a leaf, so synthesis needs
no back-off.

A :class:`Tree` is four integer arrays (no pickle): per node the question (−1 at a leaf), the yes
and no children and the leaf's pool index.  Pure NumPy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Question", "Tree", "build_tree", "cluster_loglik", "split_gains"]

POSITIONS = ("L", "C", "R")


@dataclass(frozen=True)
class Question:
    """Is the phone at ``position`` (0 left, 1 current, 2 right) in ``phones`` (indices)?"""

    name: str
    position: int
    phones: frozenset

    def answer(self, contexts: np.ndarray) -> np.ndarray:
        """``contexts`` ``(n, 3)`` phone indices -> ``(n,)`` bool."""
        return np.isin(contexts[:, self.position], list(self.phones))


def cluster_loglik(occ: np.ndarray, first: np.ndarray, second: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """``L(A)`` of clusters from pooled statistics: ``occ`` ``(...,)``, ``first`` / ``second``
    ``(..., E)``, ``floor`` ``(E,)`` -> ``(...,)`` (an empty cluster scores 0)."""
    n = np.where(occ > 0, occ, 1.0)[..., None]
    mu = first / n
    var = np.maximum(second / n - mu * mu, floor)
    E = first.shape[-1]
    return np.where(occ > 0, -0.5 * occ * (E * (1 + np.log(2 * np.pi)) + np.log(var).sum(-1)), 0.0)


def split_gains(occ, first, second, masks: np.ndarray, floor, penalty: float, min_occupancy: float) -> np.ndarray:
    """Gain Δ of each question for one node (module text): items' ``occ`` ``(n,)``, ``first`` /
    ``second`` ``(n, E)``, ``masks`` ``(n_q, n)`` bool (yes answers); ``penalty`` = α (K/2) log
    Γ_root.  A question that leaves a side below ``min_occupancy`` gets −inf.  -> ``(n_q,)``."""
    m = masks.astype(np.float64)
    yo, y1, y2 = m @ occ, m @ first, m @ second
    to, t1, t2 = occ.sum(), first.sum(0), second.sum(0)
    no, n1, n2 = to - yo, t1 - y1, t2 - y2
    gain = cluster_loglik(yo, y1, y2, floor) + cluster_loglik(no, n1, n2, floor) \
        - cluster_loglik(np.array(to), t1, t2, floor) - penalty
    ok = (yo >= min_occupancy) & (no >= min_occupancy) & (yo > 0) & (no > 0)
    return np.where(ok, gain, -np.inf)


@dataclass
class Tree:
    """A binary tree: ``question``, ``yes``, ``no``, ``leaf`` ``(n_nodes,)`` int; node 0 is the
    root, ``question[k] = −1`` marks a leaf whose pool index is ``leaf[k]``."""

    question: np.ndarray
    yes: np.ndarray
    no: np.ndarray
    leaf: np.ndarray

    @property
    def n_leaves(self) -> int:
        return int(np.sum(self.question < 0))

    def leaves(self, contexts: np.ndarray, questions) -> np.ndarray:
        """The leaf (pool index) of each context ``(n, 3)`` -> ``(n,)``: every context reaches one."""
        contexts = np.atleast_2d(np.asarray(contexts, np.int64))
        node = np.zeros(len(contexts), np.int64)
        while True:
            q = self.question[node]
            inner = q >= 0
            if not inner.any():
                return self.leaf[node]
            for k in np.unique(q[inner]):
                sel = inner & (q == k)
                yes = questions[k].answer(contexts[sel])
                node[sel] = np.where(yes, self.yes[node[sel]], self.no[node[sel]])

    def first_questions(self, questions, depth: int = 2) -> list[str]:
        """Names of the questions of the top ``depth`` levels, breadth first."""
        out, level = [], [0]
        for _ in range(depth):
            nxt = []
            for k in level:
                if self.question[k] >= 0:
                    out.append(questions[self.question[k]].name)
                    nxt += [int(self.yes[k]), int(self.no[k])]
            level = nxt
        return out


def build_tree(contexts: np.ndarray, occ: np.ndarray, first: np.ndarray, second: np.ndarray, questions,
               floor: np.ndarray, mdl_factor: float = 1.0, min_occupancy: float = 0.0, first_leaf: int = 0
               ) -> tuple[Tree, np.ndarray]:
    """Grow one tree by the MDL criterion (module text) over n items: ``contexts`` ``(n, 3)``,
    ``occ`` ``(n,)``, ``first`` / ``second`` ``(n, E)``, ``floor`` ``(E,)``.  Leaves are numbered
    ``first_leaf, first_leaf + 1, ...`` in creation order.  Returns the tree and each item's
    leaf ``(n,)``."""
    occ = np.asarray(occ, np.float64)
    E = first.shape[1]
    penalty = mdl_factor * (2 * E / 2.0) * np.log(max(occ.sum(), 1.0 + 1e-12))
    answers = np.stack([q.answer(contexts) for q in questions]) if questions else np.zeros((0, len(occ)), bool)
    question, yes, no, leaf = [], [], [], []
    item_leaf = np.empty(len(occ), np.int64)

    def new_node():
        question.append(-1), yes.append(-1), no.append(-1), leaf.append(-1)
        return len(question) - 1

    stack = [(new_node(), np.arange(len(occ)))]
    next_leaf = first_leaf
    while stack:
        node, items = stack.pop()
        best = -np.inf
        if len(items) > 1 and len(answers):
            g = split_gains(occ[items], first[items], second[items], answers[:, items], floor, penalty, min_occupancy)
            q = int(np.argmax(g))
            best = g[q]
        if best > 0:
            question[node] = q
            ans = answers[q, items]
            y, n = new_node(), new_node()
            yes[node], no[node] = y, n
            stack += [(n, items[~ans]), (y, items[ans])]  # yes first: depth first, yes branch first
        else:
            leaf[node] = next_leaf
            item_leaf[items] = next_leaf
            next_leaf += 1
    arr = lambda x: np.asarray(x, np.int64)  # noqa: E731
    return Tree(arr(question), arr(yes), arr(no), arr(leaf)), item_leaf
