"""Test-suite configuration: the ``slow`` marker behind ``make test-fast``.

``make test`` runs everything. ``make test-fast`` (``pytest -m "not slow"``) runs the modules of
:data:`FAST_MODULES`, the ones that took at most 9 s each in a full run with a cold model cache
(``pytest --durations=0`` of 2026-12-23: 42 modules, 101 s in all); every other module,
new ones included, is marked ``slow``. Re-derive the list from a ``--durations=0`` run when the
suite changes.
"""
from __future__ import annotations

import os

import pytest

# The model cache is on by default for users (helisym.model.cache.resolve_cache). The suite builds
# dozens of small configurations once each: it runs with the cache off (an entry is 17-30 MB and a
# store costs more than the build saves here) unless the environment says otherwise; the cache's
# own tests turn it on in private directories (tests/model/test_cache.py).
os.environ.setdefault("HELISYM_CACHE", "0")

#: Test modules of ``make test-fast`` (paths relative to the repository).
FAST_MODULES = frozenset({
    "tests/analysis/test_disk.py",
    "tests/model/test_core_exactness.py",
    "tests/test_docs_linear.py",
    "tests/test_architecture.py",
    "tests/analysis/test_floquet.py",
    "tests/analysis/test_frequency_match.py",
    "tests/analysis/test_inputs.py",
    "tests/analysis/test_linear.py",
    "tests/analysis/test_linear_families.py",
    "tests/analysis/test_linearize.py",
    "tests/analysis/test_plots.py",
    "tests/cli/test_cli.py",
    "tests/cli/test_cli_trim.py",
    "tests/model/test_aircraft.py",
    "tests/model/test_airfoil.py",
    "tests/model/test_assembly.py",
    "tests/model/test_atmosphere.py",
    "tests/model/test_blade.py",
    "tests/model/test_blade_dynamics.py",
    "tests/model/test_blade_foreshortening.py",
    "tests/model/test_c_source.py",
    "tests/model/test_controls.py",
    "tests/model/test_empennage.py",
    "tests/model/test_fuselage.py",
    "tests/model/test_hover_linear_sanity.py",
    "tests/model/test_inflow.py",
    "tests/model/test_inflow_hub.py",
    "tests/model/test_interrupt.py",
    "tests/model/test_mbc.py",
    "tests/model/test_outputs_cl.py",
    "tests/model/test_rigid_body.py",
    "tests/model/test_rotor_pitch_rate.py",
    "tests/model/test_rotor_steady_limit.py",
    "tests/model/test_swashplate_phase.py",
    "tests/model/test_symbolic.py",
    "tests/model/test_tail_rotor.py",
    "tests/model/test_unsteady_airfoil.py",
    "tests/model/test_validate.py",
    "tests/reliability/test_bad_inputs.py",
    "tests/test_docs_api.py",
    "tests/test_docs_correlation.py",
    "tests/test_io.py",
    "tests/test_study.py",
    "tests/trim/test_breakdown.py",
    "tests/trim/test_condition.py",
    "tests/trim/test_harmonic.py",
    "tests/trim/test_trim_hover.py",
})


def pytest_collection_modifyitems(config, items):
    slow = pytest.mark.slow
    for item in items:
        if item.nodeid.split("::")[0] not in FAST_MODULES:
            item.add_marker(slow)
