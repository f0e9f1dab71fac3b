from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from tests.view.browser import headless_chromium


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """One headless chromium per test module (starting one costs about a second)."""
    yield from headless_chromium()
