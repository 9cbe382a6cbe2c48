"""Shared test configuration: headless matplotlib."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402


@pytest.fixture
def intercept_segment_plans(monkeypatch):
    """Install a hook before every segment planner of ``plan_scene``: ``install(hook)``, where
    ``hook(task)`` sees each :class:`~mcdpr_ompl.task.SegmentTask` and returns None (the real
    planner then plans it) or a :class:`~mcdpr_ompl.task.SegmentPlan` (taken instead)."""
    from mcdpr_ompl import pipeline
    real = pipeline.segment_planner

    def install(hook):
        def wrapped(scene, opts, checker):
            inner = real(scene, opts, checker)

            class Intercepted:
                label, checker = inner.label, inner.checker

                def plan(self, task):
                    out = hook(task)
                    return inner.plan(task) if out is None else out

                def __getattr__(self, name):              # the rest of the planner (e.g. its lift)
                    return getattr(inner, name)
            return Intercepted()
        monkeypatch.setattr(pipeline, "segment_planner", wrapped)
    return install
