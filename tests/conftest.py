"""Shared test settings."""

from hypothesis import HealthCheck, settings

# Numba compilation makes the first example of a property test slow; the
# deadline would then flag compile time, not a slow property.
settings.register_profile(
    "swarmevo", deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("swarmevo")
