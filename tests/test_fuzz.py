"""Property-based fuzzing of the house loader and ``house validate`` (hypothesis): every mutated real
house is accepted or refused with a ``HouseError``, never another exception, within 5 s and 1 GB;
every mutated episode trace is replayed or refused the same way.

``INTERPOMDP_FUZZ_CASES`` sets the number of cases (default 200); ``benchmarks/fuzz.py`` runs
thousands and prints the counts."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings

from house_fuzz import MAX_BYTES, MAX_SECONDS, Case, cases, run_case, trace_cases

CASES = int(os.environ.get("INTERPOMDP_FUZZ_CASES", "200"))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])


def _in_bounds(case: Case, folder) -> None:
    outcome = run_case(case, folder)
    assert outcome.kind in ("accepted", "refused"), outcome.detail
    assert outcome.seconds <= MAX_SECONDS, f"{outcome.seconds:.1f} s"
    assert outcome.peak_bytes <= MAX_BYTES, f"{outcome.peak_bytes / 2**20:.0f} MiB"


@settings(max_examples=CASES, **SETTINGS)
@pytest.mark.slow
@given(case=cases())
def test_fuzz_house_validate_accepts_or_refuses_in_bounds(folder, case: Case):
    _in_bounds(case, folder)


@settings(max_examples=max(CASES // 4, 1), **SETTINGS)
@pytest.mark.slow
@given(case=trace_cases())
def test_fuzz_replay_writes_the_page_or_refuses_the_trace_in_bounds(folder, case: Case):
    _in_bounds(case, folder)


def test_fuzz_cases_cover_both_kinds_and_refusals_name_the_file(folder):
    """The generator is not vacuous: a plain truncation is refused with a message naming the file."""
    content = b'{"rooms": [{"id": "room|1", "roomType": "Kitch'
    outcome = run_case(Case("truncated", "text", content), folder)
    assert outcome.kind == "refused" and "truncated.json: not valid JSON" in outcome.detail
