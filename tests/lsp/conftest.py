"""Fixtures for the language-server tests: `stlc lsp` in a subprocess, a real client.

One server per client profile for the whole session (see lsp_client.py): starting one costs
seconds (lsprotocol's types alone take 2 s to import).
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from pathlib import Path

import pytest

pytest.importorskip("pygls")
pytest.importorskip("pytest_lsp")

import pytest_asyncio
from lsp_client import PROFILES, StlcClient, start


@pytest.fixture(scope="session", params=PROFILES)
def profile(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="session")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("lsp")


@pytest_asyncio.fixture(scope="session", loop_scope="session")
async def client(profile: str, workdir: Path) -> AsyncIterator[StlcClient]:
    c = await start(profile, workdir)
    yield c
    await c.shutdown_session()
    await c.stop()
