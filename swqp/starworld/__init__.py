"""Star-world reshaping (Dahlin & Karayiannidis, Algorithm 2), exact in 2-D and 3-D.

* :mod:`~swqp.starworld.kernel` -- shadows, certified admissible kernels;
* :mod:`~swqp.starworld.hull` -- star-shaped hulls with specified kernel (:class:`Proxy`);
* :mod:`~swqp.starworld.world` -- clustering loop, gap-aware merging, temporal coherence.
"""

from swqp.starworld.hull import Proxy
from swqp.starworld.kernel import ShadowClearance, kernel_points, regular_simplex, shadow_clearance
from swqp.starworld.world import (
    KernelMemory,
    StarWorld,
    StarWorldParams,
    StarWorldUpdater,
    warm_up,
)

__all__ = [
    "KernelMemory",
    "Proxy",
    "ShadowClearance",
    "StarWorld",
    "StarWorldParams",
    "StarWorldUpdater",
    "kernel_points",
    "regular_simplex",
    "shadow_clearance",
    "warm_up",
]
