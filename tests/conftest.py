"""Shared pytest configuration.

Hypothesis profiles: "ci" (the default) runs 200 examples per property with no per-example
deadline (shared CI machines have noisy timings) and no example database on disk, so runs
are reproducible and leave nothing in the work tree. Choose another profile with
HYPOTHESIS_PROFILE=dev (fast, 25 examples) or HYPOTHESIS_PROFILE=thorough (2000 examples).
"""

import os

from hypothesis import settings

settings.register_profile("ci", max_examples=200, deadline=None, database=None)
settings.register_profile("dev", max_examples=25, deadline=None, database=None)
settings.register_profile("thorough", max_examples=2000, deadline=None, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
