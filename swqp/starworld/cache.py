r"""Proof-carrying reuse of proxies between ticks (temporal coherence, DESIGN 1 and 3.1).

A star-hull proxy of a cluster depends on the members (their shapes and the
gap-aware reductions of their inflation), on the kernel ball and on the excluded
points only through the *separating faces* of :mod:`swqp.starworld.kernel`. When the
members of a cluster are the same values as in the previous build, the previous
proxy is still a valid proxy for this build if every excluded point outside the
members is strictly outside its stored polytopes: the stored pieces
:math:`P_i \supseteq \mathrm{CH}(O_i \cup K)` then keep every such :math:`\bar x`
out of the exact pieces too, which *is* the admissibility of K (DESIGN 3.1); members
inside, star-shapedness and the kernel do not depend on the excluded points.
Points inside some members but not all of them are certified again with the
shadow-clearance bound of the kernel ball. The motion slack this allows is
therefore implicit and exact: a robot point may move anywhere outside the stored
polytopes. A cluster with a moved member is rebuilt (with its previous kernel
centre as the first candidate, see :class:`~swqp.starworld.world.KernelMemory`).

The pairwise disjointness results of proxies are kept with the proxies: a pair of
reused proxies is not tested again.

A cluster whose kernel search *failed* (no certified kernel: the builder falls back to
splitting it, which needs no certificate) is remembered too, with the excluded points
of that search; the search is not run again while the members are the same values
and no excluded point moved more than :attr:`ProxyCache.failure_tolerance_m`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from swqp.starworld.hull import Proxy


@dataclass(frozen=True)
class CachedProxy:
    """One proxy of a previous build and what it was built from.

    Attributes:
        keys: value keys of the members (:meth:`ObstacleTable.value_key`), or a
            function that makes them (:attr:`member_keys` calls it once, when a later
            build first compares them: the first build of a scene makes no keys).
        shrink: the members' inflation reductions, m, bit-for-bit.
        proxy: the proxy, or ``None`` for a failed kernel search.
        kernel: the builder's kernel record (centre, radius, certificates, side).
        excluded: (q, n) the excluded points of a failed search, m (else ``None``).
    """

    keys: tuple[object, ...] | Callable[[], tuple[object, ...]]
    shrink: tuple[float, ...]
    proxy: Proxy | None
    kernel: object
    excluded: np.ndarray | None = None

    @cached_property
    def member_keys(self) -> tuple[object, ...]:
        """The value keys of the members (:attr:`keys`, made if it is a function)."""
        keys = self.keys
        return keys() if callable(keys) else keys

    @cached_property
    def face_scale(self) -> float:
        """Largest face-normal norm of the pieces: ``a.x - b`` moves by at most this per metre."""
        assert self.proxy is not None and self.proxy.pieces is not None
        A = self.proxy.pieces[0]
        return float(np.sqrt(np.einsum("pfn,pfn->pf", A, A).max()))


class ProxyCache:
    """Proxies and pair tests of recent builds, for :class:`StarWorldUpdater`.

    Each build reads the retained entries and writes the ones it uses or makes;
    :meth:`advance` then drops the entries that none of the last ``keep_builds``
    builds touched, so the cache holds at most that many builds' proxies. Keeping
    more than the last build's serves scenes that alternate between two
    clusterings, e.g. a cluster whose kernel is empty on some ticks only: its
    members' reduced-inflation proxies are reused when the split comes back.

    Args:
        failure_tolerance_m: how far any excluded point may move, m, before a failed
            kernel search of unchanged members is run again.
        keep_builds: builds an entry survives without being used (1: only the
            last build's).

    Attributes:
        hits: proxies reused since the last :meth:`clear`.
        misses: lookups that had to build (or whose certificate failed).
        failure_hits: failed kernel searches not run again since the last :meth:`clear`.
    """

    def __init__(self, failure_tolerance_m: float = 1e-3, keep_builds: int = 8) -> None:
        if int(keep_builds) < 1:
            raise ValueError("keep_builds must be >= 1")
        self.failure_tolerance_m = float(failure_tolerance_m)
        self.keep_builds = int(keep_builds)
        # keyed by cluster, restriction and the members' inflation reductions: a build
        # that splits a cluster with reduced inflation and merges it again looks up both
        self._entries: dict[tuple[frozenset[int], bool, tuple], CachedProxy] = {}
        self._age: dict[tuple[frozenset[int], bool, tuple], int] = {}  # build last used
        self._last: list[tuple[frozenset[int], bool, tuple]] = []  # keys of the last build
        self._builds = 0
        self._next: dict[tuple[frozenset[int], bool, tuple], CachedProxy] = {}
        self._pairs: dict[tuple[int, int], tuple[Proxy, Proxy, bool]] = {}
        self._next_pairs: dict[tuple[int, int], tuple[Proxy, Proxy, bool]] = {}
        self.hits = 0
        self.misses = 0
        self.failure_hits = 0

    def clear(self) -> None:
        """Forget everything."""
        self.__init__(self.failure_tolerance_m, self.keep_builds)  # type: ignore[misc]

    def failure_holds(self, entry: CachedProxy, excluded: np.ndarray) -> bool:
        """Whether a failed search of ``entry`` stands for these excluded points."""
        old = entry.excluded
        if entry.proxy is not None or old is None or old.shape != excluded.shape:
            return False
        return bool(np.all(np.abs(old - excluded) <= self.failure_tolerance_m))

    def entries(self) -> list[CachedProxy]:
        """The entries the last build used or made."""
        return [self._entries[k] for k in self._last]

    def lookup(
        self,
        cluster: frozenset[int],
        restricted: bool,
        keys: tuple[object, ...] | Callable[[], tuple[object, ...]],
        shrink: tuple,
    ) -> CachedProxy | None:
        """A retained entry of ``cluster`` if its members are the same values, else ``None``.

        ``keys``: the members' value keys, or a function that makes them (called only
        when an entry of the cluster and reductions is retained).
        """
        entry = self.retained(cluster, restricted, shrink)
        if entry is None:
            return None
        if callable(keys):
            keys = keys()
        if None in keys or entry.member_keys != keys:
            return None
        return entry

    def retained(
        self, cluster: frozenset[int], restricted: bool, shrink: tuple
    ) -> CachedProxy | None:
        """The retained entry of ``cluster`` with these reductions, of any member values
        (:meth:`lookup` compares them), or ``None``."""
        return self._entries.get((cluster, restricted, shrink))

    def store(self, cluster: frozenset[int], restricted: bool, entry: CachedProxy) -> None:
        """Keep ``entry`` for the next build."""
        self._next[(cluster, restricted, entry.shrink)] = entry

    def pair(self, pa: Proxy, pb: Proxy) -> bool | None:
        """The stored intersection result of two proxy objects, or ``None``."""
        key = (id(pa), id(pb))
        hit = self._pairs.get(key) or self._next_pairs.get(key)
        if hit is None or hit[0] is not pa or hit[1] is not pb:
            return None
        self._next_pairs[key] = hit
        return hit[2]

    def store_pair(self, pa: Proxy, pb: Proxy, value: bool) -> None:
        """Keep the intersection result of two proxies (held, so the ids stay unique)."""
        self._next_pairs[(id(pa), id(pb))] = (pa, pb, value)

    def advance(self) -> None:
        """End of a build: keep what it used or made, and what the builds before it did."""
        self._builds += 1
        made = self._next
        self._entries.update(made)
        self._age.update(dict.fromkeys(made, self._builds))
        self._last = list(made)
        self._next = {}
        oldest = self._builds - self.keep_builds  # entries last used then or before go
        if oldest >= 1:  # builds count from 1: none is that old before
            for key in [k for k, age in self._age.items() if age <= oldest]:
                del self._entries[key], self._age[key]
        if self._pairs or self._next_pairs:
            live = {id(e.proxy) for e in self._entries.values() if e.proxy is not None}
            pairs = {**self._pairs, **self._next_pairs}
            self._pairs = {k: v for k, v in pairs.items() if k[0] in live and k[1] in live}
            self._next_pairs = {}
