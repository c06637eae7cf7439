r"""Contact detection: a Verlet neighbour list with a skin, built with a k-d tree.

Candidate pairs are all site pairs of different (not both fixed) bodies whose
gap is below the *skin* :math:`s`:

.. math:: |\mathbf r_j - \mathbf r_i| < r_i + r_j + s .

The list stays valid while no site has moved more than :math:`s/2` since it was
built (two sites approaching each other by :math:`s/2` each close a gap of at
most :math:`s`), so it is rebuilt only when that happens; between rebuilds only
the candidates are tested for actual overlap. Pairs are returned sorted
(``i < j``, lexicographic), so runs are reproducible and history arrays can be
carried across rebuilds by their keys ``i * n_sites + j``.

Example
-------
>>> import numpy as np
>>> x = np.array([0.0, 1.05, 3.0]); y = np.zeros(3); r = np.full(3, 0.5)
>>> body = np.arange(3)
>>> i, j = candidate_pairs(x, y, r, body, skin=0.1)
>>> list(zip(i.tolist(), j.tolist()))
[(0, 1)]
>>> bi, bj = brute_force_pairs(x, y, r, body, skin=0.1)
>>> np.array_equal(i, bi) and np.array_equal(j, bj)
True
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["NeighborList", "candidate_pairs", "brute_force_pairs", "remap_history"]


def _filter(i, j, x, y, r, body, skin, fixed_body):
    keep = body[i] != body[j]
    if fixed_body is not None:
        keep &= ~(fixed_body[body[i]] & fixed_body[body[j]])
    i, j = i[keep], j[keep]
    dx, dy = x[j] - x[i], y[j] - y[i]
    lim = r[i] + r[j] + skin
    keep = dx * dx + dy * dy < lim * lim
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))
    return i[order].astype(np.int64), j[order].astype(np.int64)


def candidate_pairs(x, y, radius, body, skin, fixed_body=None):
    """Candidate site pairs ``(i, j)``, ``i < j``, via :class:`scipy.spatial.cKDTree`.

    Parameters
    ----------
    x, y, radius : (n_sites,) float64
        Site centres and radii.
    body : (n_sites,) int64
        Owning body of each site; pairs within one body are excluded.
    skin : float
        Extra gap allowed [length].
    fixed_body : (n_bodies,) bool, optional
        Pairs between two fixed bodies are excluded.

    Returns
    -------
    i, j : (n_pairs,) int64, sorted lexicographically.
    """
    n = x.shape[0]
    if n < 2:
        e = np.zeros(0, np.int64)
        return e, e
    tree = cKDTree(np.column_stack([x, y]))
    pairs = tree.query_pairs(2.0 * float(radius.max()) + skin, output_type="ndarray")
    if pairs.shape[0] == 0:
        e = np.zeros(0, np.int64)
        return e, e
    a, b = pairs[:, 0], pairs[:, 1]
    i, j = np.minimum(a, b), np.maximum(a, b)
    return _filter(i, j, x, y, radius, body, skin, fixed_body)


def brute_force_pairs(x, y, radius, body, skin, fixed_body=None):
    """The same pairs as :func:`candidate_pairs` by testing all :math:`n(n-1)/2` pairs (reference)."""
    n = x.shape[0]
    i, j = np.triu_indices(n, k=1)
    return _filter(i.astype(np.int64), j.astype(np.int64), x, y, radius, body, skin, fixed_body)


def remap_history(old_keys, old_history, new_keys):
    """Carry per-pair memory from an old sorted key list to a new one (zeros for new pairs).

    Parameters
    ----------
    old_keys : (m_old,) int64, sorted
    old_history : (k, m_old) float64
    new_keys : (m_new,) int64

    Returns
    -------
    (k, m_new) float64

    Example
    -------
    >>> import numpy as np
    >>> remap_history(np.array([3, 7]), np.array([[1.0, 2.0]]), np.array([7, 8])).tolist()
    [[2.0, 0.0]]
    """
    k = old_history.shape[0]
    out = np.zeros((k, new_keys.shape[0]))
    if k == 0 or old_keys.shape[0] == 0 or new_keys.shape[0] == 0:
        return out
    pos = np.searchsorted(old_keys, new_keys)
    pos = np.minimum(pos, old_keys.shape[0] - 1)
    found = old_keys[pos] == new_keys
    out[:, found] = old_history[:, pos[found]]
    return out


class NeighborList:
    """Site-site candidate pairs with a skin, rebuilt only when a site has moved more than ``skin/2``.

    Parameters
    ----------
    skin : float
        Extra gap [length] kept in the list.

    Attributes
    ----------
    i, j : (n_pairs,) int64
        Candidate pairs, sorted.
    keys : (n_pairs,) int64
        ``i * n_sites + j`` (sorted), used to carry contact history across rebuilds.
    builds : int
        Number of builds so far.
    """

    def __init__(self, skin: float):
        self.skin = float(skin)
        self.i = np.zeros(0, np.int64)
        self.j = np.zeros(0, np.int64)
        self.keys = np.zeros(0, np.int64)
        self.builds = 0
        self._x0 = None
        self._y0 = None

    def build(self, x, y, radius, body, fixed_body=None) -> None:
        """Rebuild the candidate list from site positions."""
        self.i, self.j = candidate_pairs(x, y, radius, body, self.skin, fixed_body)
        self.keys = self.i * np.int64(x.shape[0]) + self.j
        self._x0, self._y0 = x.copy(), y.copy()
        self.builds += 1

    def expire(self) -> None:
        """Make the list out of date: :meth:`max_displacement` is ``inf`` until the next :meth:`build`.

        For a caller that knows the list no longer describes the scene (sites added, a wall
        moved by hand), so that its next check rebuilds; the pairs and ``builds`` are kept.

        >>> import numpy as np
        >>> nl = NeighborList(skin=0.1)
        >>> x = np.array([0.0, 1.05]); y = np.zeros(2)
        >>> nl.build(x, y, np.full(2, 0.5), np.arange(2))
        >>> nl.max_displacement(x, y), nl.i.tolist()
        (0.0, [0])
        >>> nl.expire()
        >>> nl.max_displacement(x, y), nl.i.tolist()
        (inf, [0])
        """
        self._x0 = None

    def max_displacement(self, x, y) -> float:
        """Largest site displacement since the last build (``inf`` before the first)."""
        if self._x0 is None or self._x0.shape != x.shape:
            return np.inf
        dx, dy = x - self._x0, y - self._y0
        return float(np.sqrt(np.max(dx * dx + dy * dy))) if x.shape[0] else 0.0
