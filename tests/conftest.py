import os

from hypothesis import HealthCheck, settings

# Local runs explore new random cases each time; CI replays a fixed, derandomised set so a
# landing cannot fail on a case nobody can reproduce (failures print their seed either way).
settings.register_profile(
    "dev", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "ci", deadline=None, max_examples=100, derandomize=True, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "long", deadline=None, max_examples=2000, suppress_health_check=[HealthCheck.too_slow]
)  # for a soak: HYPOTHESIS_PROFILE=long pytest -k random
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or ("ci" if os.environ.get("CI")
                                                                else "dev"))
