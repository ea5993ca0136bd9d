"""dask.distributed's dashboard of a campaign's embedded cluster: served on 127.0.0.1 only, and
only when asked (``dashboard_address=None`` still served it, on distributed's port 8787)."""

from __future__ import annotations

import urllib.error
import urllib.request
from urllib.parse import urlparse

import pytest

from hil.campaign.execute import cluster_client

pytestmark = pytest.mark.transport


@pytest.mark.timeout(120)
def test_the_embedded_cluster_serves_its_dashboard_on_loopback_when_asked() -> None:
    with cluster_client(1, dashboard=True) as client:
        services = client.scheduler_info()["services"]
        assert "dashboard" in services
        link = urlparse(str(client.dashboard_link))
        assert link.hostname == "127.0.0.1" and link.port == services["dashboard"]
        with urllib.request.urlopen(client.dashboard_link, timeout=20) as page:
            assert page.status == 200
        assert client.scheduler.address.startswith("tcp://127.0.0.1:")
    with cluster_client(1) as client:   # its HTTP server (health, metrics) has no dashboard
        link = urlparse(str(client.dashboard_link))
        assert link.hostname == "127.0.0.1" and link.port != 8787
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(client.dashboard_link, timeout=20)
