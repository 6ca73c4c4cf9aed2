"""Test-suite settings shared by every test module.

Property-based tests run under one hypothesis profile, ``headroom``: derandomised (the
examples follow from the test's source alone, so every run and every fresh clone draws
the same cases), no example database (nothing carried over between runs), no deadline
(the 2-core reference machine is shared and its timings vary). A test may still lower
``max_examples`` with its own ``@settings``; it inherits the rest from this profile.
``HYPOTHESIS_PROFILE=explore`` draws fresh random cases instead (for hunting bugs
locally, never in CI).

The default head (layout ``ears``) is built from the package data
``sim/data/arrays/locata_benchmark2.csv``. Should that file be absent (a damaged copy), a
test that fails because it could not be read (its error names the file) is reported as
skipped, with the file in the reason; every other failure stays a failure.
"""

import os

import pytest
from hypothesis import HealthCheck, settings

from sim.head.factory import EARS_POSITIONS

settings.register_profile(
    "headroom", derandomize=True, database=None, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("explore", derandomize=False, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "headroom"))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A failure naming the absent positions file of the default head -> a skip."""
    outcome = yield
    rep = outcome.get_result()
    if rep.passed or rep.skipped or call.excinfo is None or EARS_POSITIONS.is_file():
        return
    if str(EARS_POSITIONS) in str(call.excinfo.value) or EARS_POSITIONS.name in str(
            call.excinfo.value):
        rep.outcome = "skipped"
        rep.longrepr = (str(item.path), item.location[1] or 0,
                        f"Skipped: needs {EARS_POSITIONS} (the default head's microphone "
                        f"positions, package data of sim), not present")


@pytest.fixture
def clean_registries():
    """Restore every registry (and the record of imported plugins) after the test: the
    plugin, head-model and scene-generator tests register their own entries."""
    from sim.scenario import plugins

    saved = [(reg, dict(reg)) for reg in (*plugins.REGISTRIES.values(), plugins._IMPORTED)]
    yield
    for reg, before in saved:
        reg.clear()
        reg.update(before)
