"""Fixtures for the simulator's tests: one tracer run per Mitsuba backend.

Mitsuba's variant is process-global but can be switched between tests (``mi.set_variant``); scenes
hold a Mitsuba scene of the variant they were first traced under, so each test builds its own.
Only the JIT variants run the wavefront tracer (``radarsim.backend.TRACER_VARIANTS``); the others
are skipped with the reason (not compiled in, no CUDA device, or ``$RADARSIM_VARIANT`` pinning one).
"""

from __future__ import annotations

import os

import pytest

from radarsim.backend import TRACER_VARIANTS, variant_unavailable


def _skip_reason(variant: str) -> str | None:
    pinned = os.environ.get("RADARSIM_VARIANT")
    if pinned and pinned != variant:
        return f"RADARSIM_VARIANT={pinned} pins the tracer's variant"
    return variant_unavailable(variant)


def _variant_params() -> list:
    params = []
    for variant in TRACER_VARIANTS:
        reason = _skip_reason(variant)
        marks = [pytest.mark.skip(reason=reason)] if reason else []
        params.append(pytest.param(variant, id=variant, marks=marks))
    return params


@pytest.fixture(params=_variant_params())
def tracer_variant(request) -> str:
    """Run the test under each tracer variant present here, then restore the process's default."""
    from radarsim.backend import mitsuba

    mi = mitsuba()  # sets the default variant first, so that it is what gets restored
    default = mi.variant()
    mi.set_variant(request.param)
    try:
        yield request.param
    finally:
        mi.set_variant(default)
