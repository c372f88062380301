"""Shared test configuration: every test run starts from an empty tube cache.

The cache (``$STT_ENV_CACHE``) would otherwise carry tubes from earlier runs on the same
machine, and a test that only passes with them would fail on a fresh one. Set in
``pytest_configure`` so subprocesses (CLI tests, pool workers) inherit it.
"""

import os
import tempfile


def pytest_configure(config):
    if "STT_ENV_TEST_KEEP_CACHE" not in os.environ:  # set it to test against your own cache
        os.environ["STT_ENV_CACHE"] = tempfile.mkdtemp(prefix="stt_env-test-cache-")
