"""Star-world reshaping (Dahlin & Karayiannidis, Algorithm 2) in 2-D and 3-D."""

from swqp.starworld.hull import Proxy
from swqp.starworld.kernel import Kernel, Memory
from swqp.starworld.reuse import StarWorldUpdater
from swqp.starworld.world import StarWorld, StarWorldParams

__all__ = ["Kernel", "Memory", "Proxy", "StarWorld", "StarWorldParams", "StarWorldUpdater"]
