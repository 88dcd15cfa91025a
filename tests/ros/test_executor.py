"""The executor every process of the suite spins (auv_formation.ros.make_executor)."""

import pytest
from rclpy.executors import SingleThreadedExecutor

from auv_formation.errors import ConfigError
from auv_formation.ros import make_executor

from .helpers import ros_context

pytestmark = pytest.mark.ros


def test_default_is_the_events_executor_and_single_falls_back(monkeypatch):
    with ros_context() as (ctx, _, _domain):
        monkeypatch.delenv("AUV_EXECUTOR", raising=False)
        assert type(make_executor(ctx)).__name__ == "EventsExecutor"
        monkeypatch.setenv("AUV_EXECUTOR", "single")
        ex = make_executor(ctx)
        assert isinstance(ex, SingleThreadedExecutor)
        ex.shutdown()


def test_an_unknown_executor_is_refused_with_the_variable_and_the_choices(monkeypatch):
    monkeypatch.setenv("AUV_EXECUTOR", "multi")
    with pytest.raises(ConfigError, match=r"AUV_EXECUTOR='multi'.*'events'.*'single'"):
        make_executor()
