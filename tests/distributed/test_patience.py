"""The process tests' waits (tests/distributed/conftest.py): liveness, stretched by load."""

from __future__ import annotations

import time

import pytest

from tests.distributed import conftest
from tests.distributed.conftest import load_factor, wait_for


def test_the_factor_is_the_load_per_core_between_1_and_8(monkeypatch):
    monkeypatch.delenv("SWARMEVO_TEST_PATIENCE", raising=False)
    monkeypatch.setattr(conftest.os, "cpu_count", lambda: 2)
    for load, factor in ((0.3, 1.0), (2.0, 1.0), (5.0, 2.5), (40.0, 8.0)):
        monkeypatch.setattr(conftest.os, "getloadavg", lambda load=load: (load, 0.0, 0.0))
        assert load_factor() == factor
    monkeypatch.setenv("SWARMEVO_TEST_PATIENCE", "3")
    assert load_factor() == 3.0


def test_a_condition_that_never_holds_fails_after_the_stretched_timeout(monkeypatch):
    monkeypatch.setenv("SWARMEVO_TEST_PATIENCE", "2")
    start = time.monotonic()
    with pytest.raises(AssertionError, match=r"timed out waiting for nothing .*load factor 2\.0"):
        wait_for(lambda: False, 0.2, "nothing", poll=0.01)
    assert 0.4 <= time.monotonic() - start < 5.0


def test_a_condition_that_holds_later_is_waited_for(monkeypatch):
    monkeypatch.setenv("SWARMEVO_TEST_PATIENCE", "1")
    ready = time.monotonic() + 0.1
    wait_for(lambda: time.monotonic() >= ready, 5.0, "the clock", poll=0.01)
