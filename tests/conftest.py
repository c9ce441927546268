"""Shared fixtures for the physics tests (FMU fixtures live in tests/fmu_helpers.py)."""

import pytest

from pantocat.catenary import CatenaryModel, reference_description


@pytest.fixture(scope="session")
def reference_model():
    """The EN 50318 reference catenary, 10 spans, 0.25 m elements (the default model)."""
    return CatenaryModel(reference_description(), element_length=0.25)


@pytest.fixture(scope="session")
def short_reference_model():
    """Reference catenary data on 4 spans, 0.5 m elements: cheap dynamic tests."""
    return CatenaryModel(reference_description(n_spans=4), element_length=0.5)
