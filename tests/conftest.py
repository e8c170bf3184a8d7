"""The suite's scheduling on pytest-xdist workers: under ``--dist loadgroup`` (the default of
``addopts``), a worker that holds no ``xdist_group`` yet takes the next group first, and one that
holds a group takes another only when no other test is left: the two long serial groups (the ROS
tests, one after another; the local model's tests, one server) run side by side, never one after
the other on the same worker.

Bytecode is cached even where ``PYTHONDONTWRITEBYTECODE`` is set: without it each worker recompiles
every module it imports and pytest rewrites the assertions of every test module again, about five
seconds of each worker's collection (the ``__pycache__`` folders are ignored by git)."""

from __future__ import annotations

import sys

import pytest

sys.dont_write_bytecode = False

try:
    from xdist.scheduler import LoadGroupScheduling
except ImportError:  # pytest-xdist absent: the suite runs in one process
    LoadGroupScheduling = None


@pytest.hookimpl(optionalhook=True)  # a hook of pytest-xdist's, unknown without it
def pytest_xdist_make_scheduler(config, log):
    if LoadGroupScheduling is None or config.getvalue("dist") != "loadgroup":
        return None
    return GroupsApartScheduling(config, log)


if LoadGroupScheduling is not None:

    class GroupsApartScheduling(LoadGroupScheduling):
        """:class:`LoadGroupScheduling` that hands a worker a group first while it holds none, and
        a second one only when no other test is left."""

        def _assign_work_unit(self, node) -> None:
            def groups_of(n) -> list[str]:  # a group's scope is its name; a test's, its node id
                return [scope for scope in self.assigned_work.get(n, {}) if "::" not in scope]

            try:  # xdist's internals (3.5-3.9); where they differ, its own order
                groups = [scope for scope in self.workqueue if "::" not in scope]
                tests = (scope for scope in self.workqueue if "::" in scope)
                if groups and not groups_of(node):
                    pick = groups[0]
                else:  # a second group on this worker only when nothing else is left
                    pick = next(tests, None) or next(iter(self.workqueue))
                self.workqueue.move_to_end(pick, last=False)
            except (AttributeError, TypeError):
                pass
            super()._assign_work_unit(node)
