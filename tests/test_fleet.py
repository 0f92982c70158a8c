"""The fleet's EM on Dask (sensormodels.fleet) against the single-machine fits of the same
readings: equal to the bit in this process and on a local cluster of two worker processes,
grouped by log and pooled; a worker killed mid-fit and a fit stopped and resumed change
nothing; unreadable logs and empty groups are reported by name."""

from __future__ import annotations

import json
import os
import shutil
import signal

import numpy as np
import pytest

import sensormodels as sm
from conftest import DATA, shared
from sensormodels import fleet, learning
from sensormodels.mapping import build_map
from sensormodels.models.beam import fit_beam_em
from sensormodels.scan import with_poses_of

# A Dask cluster that stops answering fails its test, not the whole run (pytest-timeout).
pytestmark = pytest.mark.timeout(600)

INTEL = str(DATA / "carmen" / "intel-corrected.log.gz")
#: Small chunks, so that even the embedded log is many chunks on several workers.
SMALL = 5 * fleet.BLOCK


def single(path: str, reference: str | None = None) -> tuple:
    """The single-machine route: the log (its raw scans keyed to the reference's poses), the
    map built from it, the beam readings with z* and the end-point distances."""
    log = sm.read_log(path)
    if reference:
        log = with_poses_of(log, sm.read_log(reference))
    grid = build_map(log).grid
    data = learning.beam_data(log, grid)
    return log, grid, data, learning.end_point_distances(log, grid)


@pytest.fixture(scope="module")
def intel():
    return single(INTEL)


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    )
    with distributed.Client(cluster) as c:
        c.wait_for_workers(2, timeout=120)  # a cluster that never starts fails, not hangs
        yield c
    cluster.close()


def test_in_this_process_the_fleet_fit_is_the_single_machine_fit_to_the_bit(intel):
    log, grid, data, distances = intel
    beam = fleet.fit([INTEL], chunk_readings=SMALL)
    assert beam.readings == {INTEL: len(data)} and len(data) > 4 * SMALL
    want = fit_beam_em(data.z, data.z_exp, log.range_max)
    got = beam.groups[INTEL]
    assert got.params == want.params
    assert got.log_likelihood_trace == want.log_likelihood_trace
    assert (got.iterations, got.converged) == (want.iterations, want.converged)
    field = fleet.fit([INTEL], model="likelihood_field", chunk_readings=SMALL)
    want_field = sm.LikelihoodFieldParams.fit(
        distances, log.range_max, min_sigma=grid.resolution / 2
    )
    assert field.groups[INTEL].params == want_field.params
    assert field.groups[INTEL].log_likelihood_trace == want_field.log_likelihood_trace


def test_a_pooled_group_is_the_pooled_single_machine_fit(intel, tmp_path):
    log, _, data, _ = intel
    twin = str(tmp_path / "twin.log.gz")
    shutil.copy(INTEL, twin)
    pooled = fleet.fit([INTEL, twin], group_by="pooled", chunk_readings=SMALL)
    assert pooled.logs == {"pooled": [INTEL, twin]}
    want = fit_beam_em([data.z, data.z], [data.z_exp, data.z_exp], log.range_max)
    assert pooled.groups["pooled"].params == want.params
    # Pooled at one laser, the fit of the readings twice is that of the readings once (the
    # sums double), up to the blocks' rounding.
    once = fit_beam_em(data.z, data.z_exp, log.range_max).params
    assert want.params.sigma_hit == pytest.approx(once.sigma_hit, rel=1e-8)
    assert want.params.z_hit == pytest.approx(once.z_hit, abs=1e-9)


def test_on_two_worker_processes_the_fit_is_the_same_and_spread_over_both(intel, client):
    log, grid, data, distances = intel
    seen: list[int] = []

    def progress(group: str, iteration: int, ll: float) -> None:
        held = client.has_what()
        seen.append(sum(1 for keys in held.values() if keys))

    got = fleet.fit([INTEL], client=client, chunk_readings=SMALL, progress=progress)
    assert got.groups[INTEL].params == fit_beam_em(data.z, data.z_exp, log.range_max).params
    assert max(seen) == 2  # both workers held chunks
    field = fleet.fit([INTEL], client=client, model="likelihood_field", chunk_readings=SMALL)
    want = sm.LikelihoodFieldParams.fit(distances, log.range_max, min_sigma=grid.resolution / 2)
    assert field.groups[INTEL].params == want.params


def shared_logs() -> list[fleet.FleetLog]:
    """The corrected logs of ../shared/data/carmen and the raw benchmark logs, each raw log's
    scans at the poses of its corrected log (the raw logs have odometry only)."""
    carmen = ("aces-corrected", "csail-corrected", "freiburg-079-corrected", "intel-corrected")
    logs = [fleet.FleetLog(str(shared("carmen", f"{n}.log.gz"))) for n in carmen]
    for raw, corrected in (("intel", "intel-corrected"), ("fr079", "freiburg-079-corrected")):
        path = str(shared("slam-benchmark", f"{raw}.clf.gz"))
        logs.append(fleet.FleetLog(path, reference=str(shared("carmen", f"{corrected}.log.gz"))))
    return logs


def test_the_shared_logs_by_log_and_pooled_on_two_workers_are_the_single_machine_fits(client):
    logs = shared_logs()
    readings = [single(x.path, x.reference) for x in logs]
    by_log = fleet.fit(logs, client=client)
    pooled = fleet.fit(logs, client=client, group_by="pooled")
    zs = [d.z for _, _, d, _ in readings]
    es = [d.z_exp for _, _, d, _ in readings]
    ranges = [log.range_max for log, _, _, _ in readings]
    for spec, z, e, r in zip(logs, zs, es, ranges, strict=True):
        want = fit_beam_em(z, e, r).params
        assert_close(by_log.groups[spec.path].params, want)
    assert_close(pooled.groups["pooled"].params, fit_beam_em(zs, es, ranges).params)
    assert pooled.readings["pooled"] == sum(len(z) for z in zs)
    assert len(set(ranges)) == 3  # pooled over lasers of 50, 81.83 and 81.91 m
    # The likelihood field, by log (to the bit) and pooled (against the distances joined: their
    # blocks fall elsewhere, so to the rounding of the sums).
    field = fleet.fit(logs, client=client, model="likelihood_field")
    for spec, (log, grid, _, d) in zip(logs, readings, strict=True):
        want = sm.LikelihoodFieldParams.fit(d, log.range_max, min_sigma=grid.resolution / 2)
        assert field.groups[spec.path].params == want.params
    joined = fleet.fit(logs, client=client, model="likelihood_field", group_by="pooled")
    both = np.concatenate([d for _, _, _, d in readings])
    want = sm.LikelihoodFieldParams.fit(both, max(ranges), min_sigma=0.025)
    got = joined.groups["pooled"].params
    assert got.sigma_hit == pytest.approx(want.params.sigma_hit, rel=1e-6)
    assert got.z_hit == pytest.approx(want.params.z_hit, abs=1e-8)


def assert_close(got, want) -> None:
    """Equal to 1e-9, each number (they are equal to the bit where the single-machine fit cuts
    its readings at the same blocks, which it does here)."""
    for name in ("z_hit", "z_short", "z_max", "z_rand", "sigma_hit", "lambda_short"):
        assert getattr(got, name) == pytest.approx(getattr(want, name), rel=1e-9, abs=1e-12), name


def test_a_worker_killed_mid_fit_changes_nothing(intel, client):
    log, _, data, _ = intel
    pids = client.run(os.getpid)
    killed: list[int] = []

    def progress(group: str, iteration: int, ll: float) -> None:
        if iteration == 1:
            pid = pids[max(client.has_what().items(), key=lambda kv: len(kv[1]))[0]]
            os.kill(pid, signal.SIGKILL)  # the worker holding the most chunks, abruptly
            killed.append(pid)

    got = fleet.fit([INTEL], client=client, chunk_readings=SMALL, progress=progress)
    assert killed
    assert got.groups[INTEL].params == fit_beam_em(data.z, data.z_exp, log.range_max).params
    client.wait_for_workers(2, timeout=60)


class Stop(Exception):
    pass


def test_a_fit_stopped_and_resumed_from_its_checkpoint_ends_where_the_unbroken_fit_ends(
    tmp_path,
):
    saved = tmp_path / "fit.json"
    for model in ("beam", "likelihood_field"):
        unbroken = fleet.fit([INTEL], model=model, chunk_readings=SMALL)

        def stop(group: str, iteration: int, ll: float) -> None:
            if iteration == 2:
                raise Stop

        with pytest.raises(Stop):
            fleet.fit([INTEL], model=model, chunk_readings=SMALL, checkpoint=saved, progress=stop)
        assert json.loads(saved.read_text())["groups"][INTEL]["iterations"] == 2
        seen: list[int] = []
        resumed = fleet.fit(
            [INTEL],
            model=model,
            chunk_readings=SMALL,
            checkpoint=saved,
            progress=lambda g, i, ll, seen=seen: seen.append(i),
        )
        assert seen[0] == 3  # went on after the second iteration
        assert resumed.groups[INTEL].params == unbroken.groups[INTEL].params
        assert (
            resumed.groups[INTEL].log_likelihood_trace
            == unbroken.groups[INTEL].log_likelihood_trace
        )
        with pytest.raises(sm.FileFormatError, match="checkpoint of a"):
            other = "likelihood_field" if model == "beam" else "beam"
            fleet.fit([INTEL], model=other, checkpoint=saved)
        saved.unlink()


def test_a_log_that_cannot_be_read_fails_the_fit_or_is_skipped_by_name(intel, tmp_path):
    broken = tmp_path / "broken.log"
    broken.write_text("FLASER 3 1.0 2.0\n")
    with pytest.raises(sm.FileFormatError, match="broken.log"):
        fleet.fit([INTEL, str(broken)])
    skipped = fleet.fit([INTEL, str(broken)], on_error="skip", chunk_readings=SMALL)
    assert list(skipped.failed) == [str(broken)]
    assert list(skipped.groups) == [INTEL]
    missing = str(tmp_path / "missing.log")
    with pytest.raises(sm.SensorModelsError, match="group 'b': none of its logs"):
        fleet.fit([INTEL, missing], group_by={INTEL: "a", missing: "b"}, on_error="skip")


def test_logs_by_url_and_bad_arguments(intel):
    fsspec = pytest.importorskip("fsspec")
    log, _, data, _ = intel
    with open(INTEL, "rb") as src, fsspec.open("memory://fleet/intel.log.gz", "wb") as dst:
        dst.write(src.read())
    for url in ("memory://fleet/intel.log.gz", "file://" + INTEL):
        got = fleet.fit([url], chunk_readings=SMALL)
        assert got.groups[url].params == fit_beam_em(data.z, data.z_exp, log.range_max).params
    with pytest.raises(sm.InvalidArgumentError, match="group_by"):
        fleet.fit([INTEL], group_by="robot")
    with pytest.raises(sm.InvalidArgumentError, match="maps: 2 maps for 1 logs"):
        fleet.fit([INTEL], maps=["a.yaml", "b.yaml"])
    with pytest.raises(sm.InvalidArgumentError, match="logs"):
        fleet.fit(INTEL)
    with pytest.raises(sm.InvalidArgumentError, match="on_error"):
        fleet.fit([INTEL], on_error="ignore")
    with pytest.raises(sm.InvalidArgumentError, match="log 1"):
        fit_beam_em([data.z, np.array([np.nan])], [data.z_exp, np.array([1.0])], log.range_max)


def test_the_command_line_prints_the_fit_and_names_bad_logs_and_schedulers(intel, capsys, tmp_path):
    from sensormodels.cli import main

    log, _, data, _ = intel
    assert main(["fleet", "fit", INTEL, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    want = fit_beam_em(data.z, data.z_exp, log.range_max)
    group = out["groups"][INTEL]
    assert group["params"]["sigma_hit"] == want.params.sigma_hit
    assert group["readings"] == len(data) and group["iterations"] == want.iterations
    assert group["at_bounds"] == ["lambda_short"] and group["converged"] is False
    missing = str(tmp_path / "missing.log")
    assert main(["fleet", "fit", INTEL, missing]) == 3
    err = capsys.readouterr().err
    assert err.count(missing) == 1 and "log not found" in err
    assert main(["fleet", "fit", INTEL, missing, "--on-error", "skip", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["failed"] == {missing: "log not found"}
    assert main(["fleet", "fit", INTEL, "--scheduler", "nonsense"]) == 2
    assert "--scheduler nonsense" in capsys.readouterr().err
    assert main(["fleet", "fit", INTEL, "--reference", "nonsense"]) == 2
    assert "RAW_LOG=CORRECTED_LOG" in capsys.readouterr().err


def test_a_refit_from_the_last_fit_starts_there():
    for model in ("beam", "likelihood_field"):
        first = fleet.fit([INTEL], model=model, chunk_readings=SMALL).groups[INTEL]
        again = fleet.fit([INTEL], model=model, start={INTEL: first.params}).groups[INTEL]
        # From the fixed point, the first change is below the tolerance: one SQUAREM cycle
        # (beam), two E-steps (the field, whose iterations count E-steps).
        assert again.iterations <= 2 < first.iterations
        assert again.log_likelihood_trace[0] == pytest.approx(
            first.log_likelihood_per_beam, abs=1e-9
        )
    with pytest.raises(sm.InvalidArgumentError, match="start: BeamParams for group"):
        fleet.fit([INTEL], model="likelihood_field", start=first_beam())


def first_beam() -> sm.BeamParams:
    return sm.BeamParams(0.7, 0.1, 0.1, 0.1, 0.1, 1.0, max_range=81.83)


def test_a_pooled_fit_weighs_each_log_alike_on_request(intel):
    log, _, data, _ = intel
    half = len(data) // 2
    z, e = [data.z, data.z[:half]], [data.z_exp, data.z_exp[:half]]
    r = log.range_max
    plain = fit_beam_em(z, e, r)
    assert fit_beam_em(z, e, r, log_weights=[1.0, 1.0]).params == plain.params
    # Every log alike: the half log counts twice, as if it were pooled twice.
    alike = fit_beam_em(z, e, r, log_weights="alike").params
    twice = fit_beam_em([*z, data.z[:half]], [*e, data.z_exp[:half]], r).params
    assert alike.sigma_hit == pytest.approx(twice.sigma_hit, rel=1e-7)
    assert alike.z_hit == pytest.approx(twice.z_hit, abs=1e-8)
    assert alike.sigma_hit != pytest.approx(plain.params.sigma_hit, rel=1e-4)
    with pytest.raises(sm.InvalidArgumentError, match="only for a pooled fit"):
        fit_beam_em(data.z, data.z_exp, r, log_weights="alike")
    with pytest.raises(sm.InvalidArgumentError, match="weight 0 is 0"):
        fit_beam_em(z, e, r, log_weights=[0.0, 1.0])


def test_the_command_line_spells_the_field_as_fit_does(intel, capsys):
    from sensormodels.cli import main

    log, grid, _, distances = intel
    assert main(["fleet", "fit", INTEL, "--model", "likelihood-field", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    want = sm.LikelihoodFieldParams.fit(distances, log.range_max, min_sigma=grid.resolution / 2)
    assert out["model"] == "likelihood_field"
    assert out["groups"][INTEL]["params"]["sigma_hit"] == want.params.sigma_hit


def test_the_range_law_on_two_workers_is_the_single_machine_fit(intel, client):
    log, _, data, _ = intel
    got = fleet.fit([INTEL], client=client, chunk_readings=SMALL, sigma_law="linear")
    want = fit_beam_em(data.z, data.z_exp, log.range_max, sigma_law="linear")
    assert want.params.sigma_hit_slope > 0.001
    assert got.groups[INTEL].params == want.params
    assert got.groups[INTEL].log_likelihood_trace == want.log_likelihood_trace
    with pytest.raises(sm.InvalidArgumentError, match="sigma_law: 'linear' is the beam"):
        fleet.fit([INTEL], model="likelihood_field", sigma_law="linear")
