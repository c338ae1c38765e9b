"""Paths shared by the package's tests."""

import pathlib

import pytest

REPOSITORY = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture
def repository():
    return REPOSITORY
