"""lttconvoy-batch on a Dask cluster: a local cluster (scheduler and two
worker processes on loopback, inside the isolated namespace) gives the same
records as the local process pool; a cluster that cannot give them is refused."""

from __future__ import annotations

import json
import subprocess
import sys

import distributed
import pytest
from conftest import requires_isolation

from lttconvoy_ros.core.errors import ConvoyError
from lttconvoy_ros.experiments import cluster

CASE = ['--cases', '2D N=3 SI line obstacles', '--seeds', '4', '--chunk', '2', '--formulations', 'standoff,faithful',
        '--no-progress']


def batch(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'lttconvoy_ros.cli.batch', *args], capture_output=True, text=True,
                          timeout=600)


@requires_isolation
def test_a_dask_cluster_gives_the_records_of_a_local_run(tmp_path):
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                                  scheduler_port=0, dashboard_address=None) as local_cluster:
        remote = batch(*CASE, '--scheduler', local_cluster.scheduler_address, '--out', str(tmp_path / 'cluster'))
    assert remote.returncode == 0, remote.stderr
    assert 'on the Dask cluster at tcp://127.0.0.1:' in remote.stdout
    local = batch(*CASE, '--workers', '2', '--out', str(tmp_path / 'local'))
    assert local.returncode == 0, local.stderr
    runs = {name: json.loads((tmp_path / name / 'results.json').read_text())['runs'] for name in ('cluster', 'local')}
    assert len(runs['local']) == 8 and {(r['formulation'], r['seed']) for r in runs['local']} == \
        {(f, s) for f in ('standoff', 'faithful') for s in range(4)}
    assert runs['cluster'] == runs['local']


def test_an_unreachable_scheduler_is_one_clear_error(monkeypatch):
    monkeypatch.setattr(cluster, 'CONNECT_TIMEOUT_S', 1.0)
    with pytest.raises(ConvoyError, match='cannot reach the Dask scheduler at tcp://127.0.0.1:9'):
        with cluster.cluster_executor('tcp://127.0.0.1:9'):
            pass


class FakeClient:
    def __init__(self, digests: dict[str, str]) -> None:
        self.digests = digests

    def scheduler_info(self) -> dict:
        return {'workers': {address: {} for address in self.digests}}

    def run(self, function):
        return dict(self.digests)


def test_workers_with_other_sources_or_none_at_all_are_refused():
    ours = cluster.package_digest()
    cluster._check_workers(FakeClient({'tcp://a:1': ours, 'tcp://b:1': ours}), 'tcp://s:8786')
    with pytest.raises(ConvoyError, match=r'tcp://b:1 run other lttconvoy_ros sources'):
        cluster._check_workers(FakeClient({'tcp://a:1': ours, 'tcp://b:1': 'other'}), 'tcp://s:8786')
    with pytest.raises(ConvoyError, match='has no workers'):
        cluster._check_workers(FakeClient({}), 'tcp://s:8786')
