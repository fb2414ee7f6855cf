"""Monte Carlo over manufacturing tolerance (issue 10, item 4): Table 5 sampled, Table 8 compared.

The fast tests solve a 1701-DOF mesh of the thesis plate (Table 24 mesh 3) as "the model's mesh"
and its coarse version for the samples; the slow test is the real run on models/thesis_plate.toml.
"""

import json

import numpy as np
import pytest

from avc.errors import InvalidRequestError
from avc.gap.tolerance import (CLAMP_FITTED, PROTOTYPES, TABLE5_EPOXY_MM, TABLE5_MM, TABLE8_HZ, Scenario,
                               Tolerances, compare_table8, monte_carlo, with_bond)

PLATE = "models/thesis_plate.toml"
MESH3 = (("beam.breaks_mm", [0, 8, 28, 48, 68, 88, 108]), ("section.nx", 3))


def _run(n, seed=0, scale=1.0, scenarios=("dimensions",), workers=0, **kw):
    return monte_carlo(PLATE, n, seed, MESH3, Tolerances(spread_scale=scale), scenarios, check=0,
                       n_workers=workers, progress=False, **kw)


def test_inputs_are_table5_and_table8(reference):
    """The sampled dimensions are Table 5's prototypes 1-3 and the comparison rows are Table 8 (exact copies)."""
    dims = reference["plate"]["measured_dimensions_mm"]
    assert TABLE5_MM[("substrate_thickness", "thickness")] == tuple(dims["aluminium_thickness_E"][:3])
    assert TABLE5_MM[("patch_thickness", "thickness")] == tuple(dims["piezo_thickness_C"][:3])
    assert TABLE5_MM[("patch_position", "offset")] == tuple(dims["clamp_to_piezo_F"][:3])
    assert TABLE5_EPOXY_MM == tuple(dims["epoxy_thickness_D"][:3])
    protos = reference["prototypes"]
    assert [TABLE8_HZ[p] for p in PROTOTYPES] == [tuple(r) for r in protos["measured_hz"]]
    assert TABLE8_HZ["Adjusted"] == tuple(protos["adjusted_model_hz"])
    assert TABLE8_HZ["Ideal"] == tuple(protos["ideal_model_hz"])


def test_draws_are_seeded_and_follow_the_measured_spread(reference):
    """Same seed, same samples; the draws' mean and std match Table 5's (sampling error, 4 sigma)."""
    tol = Tolerances()
    a, b, c = tol.draw(4000, 5), tol.draw(4000, 5), tol.draw(4000, 6)
    assert a == b and a != c
    c_mm = np.array(reference["plate"]["measured_dimensions_mm"]["piezo_thickness_C"][:3])
    x = np.array([s["patch_thickness"]["thickness"] for s in a["dimensions"]]) * 1e3
    sd = c_mm.std(ddof=1)
    assert abs(x.mean() - c_mm.mean()) < 4 * sd / np.sqrt(x.size)
    assert abs(x.std() / sd - 1) < 4 / np.sqrt(2 * x.size)
    k = np.array([s["clamp_compliance"]["stiffness"] for s in a["dimensions+clamp"]])
    assert min(CLAMP_FITTED) <= k.min() and k.max() <= max(CLAMP_FITTED)
    # common random numbers: the clamp scenario has the same dimensions
    assert all(d.items() <= cl.items() for d, cl in zip(a["dimensions"], a["dimensions+clamp"]))


def test_seeded_run_is_reproducible_through_dask():
    """A seeded run gives the same frequencies in this process and on a dask cluster reached by its
    scheduler address, as ``--scheduler`` does (tolerance 1e-9: only the eigensolver's rounding differs)."""
    from dask.distributed import LocalCluster
    serial = _run(4, seed=11).scenarios["dimensions"].f_hz
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=40) as cluster:
        remote = _run(4, seed=11, scheduler=cluster.scheduler_address).scenarios["dimensions"].f_hz
    assert np.allclose(serial, remote, rtol=1e-9, atol=0)
    assert not np.allclose(serial, _run(4, seed=12).scenarios["dimensions"].f_hz, rtol=1e-6)


def test_spread_grows_with_the_tolerance():
    """Std of the frequencies against the spread factor: zero at 0 (every sample is the centre, which the
    mesh correction maps onto the model mesh's centre exactly, 1e-12), and linear to first order
    (ratio 2 +- 10 % from 1x to 2x the Table 5 spread, the same standard normal draws)."""
    zero = _run(6, scale=0.0).scenarios["dimensions"].f_hz
    centre = monte_carlo(PLATE, 2, 0, MESH3, Tolerances(spread_scale=0.0), ("dimensions",), coarse=False,
                         n_workers=0, progress=False).scenarios["dimensions"].f_hz
    assert np.allclose(zero, centre[0], rtol=1e-12) and np.all(zero.std(0) < 1e-9 * zero.mean(0))
    one, two = _run(6, scale=1.0).scenarios["dimensions"].f_hz, _run(6, scale=2.0).scenarios["dimensions"].f_hz
    assert np.all(one.std(0) > 1e-4 * one.mean(0))                # the samples do move the frequencies
    ratio = two.std(0, ddof=1) / one.std(0, ddof=1)
    assert np.all(np.abs(ratio - 2) < 0.2), ratio


def test_compliant_clamp_lowers_every_frequency():
    """Replacing the fixed clamp by springs relaxes a constraint: every frequency of every sample drops
    (Rayleigh's theorem on constraints), and the clamp range widens the spread of mode 1."""
    r = _run(4, seed=2, scenarios=("dimensions", "dimensions+clamp"))
    dims, clamp = r.scenarios["dimensions"].f_hz, r.scenarios["dimensions+clamp"].f_hz
    assert np.all(clamp < dims)
    assert clamp[:, 0].std() > dims[:, 0].std()


def test_bond_tolerance_samples_the_epoxy_thickness():
    """with_bond: every sample carries Table 5's epoxy thickness (D, mean 0.07 mm) and the fixed modulus;
    the bond layers enter the model (five layers) and a seeded 3-sample run predicts finite modes."""
    tol = with_bond(Tolerances())
    centre = tol.centre(clamp=False)
    assert centre["bond_layer"] == pytest.approx({"thickness": 0.07e-3, "E": 3e9}, rel=1e-12)
    thickness = [p["bond_layer"]["thickness"] for p in tol.prototypes()["dimensions"]]
    assert thickness == pytest.approx([0.07e-3, 0.06e-3, 0.08e-3], rel=1e-12)
    r = monte_carlo(PLATE, 3, 4, MESH3, tol, ("dimensions",), check=0, n_workers=0, progress=False)
    f = r.scenarios["dimensions"].f_hz
    assert f.shape == (3, 3) and np.all(np.isfinite(f)) and np.all(np.diff(f, axis=1) > 0)


def test_table8_comparison_on_known_samples():
    """compare_table8 on a uniform grid of 'samples' (closed-form percentiles and z-scores, 1e-9)."""
    grid = np.linspace(60.0, 100.0, 401)
    f = np.column_stack([grid, grid * 6, grid * 14])
    out = compare_table8(Scenario("grid", [{}] * grid.size, f, np.ones(3), None))
    p5, p95 = np.percentile(grid, [5, 95])
    row = out["rows"]["Prot. 2"]                                   # 81.5 Hz, 514.4 Hz, 1307.5 Hz
    assert row["inside_5_95"] == [True, True, True]
    assert row["percentile"][0] == pytest.approx(np.mean(grid <= 81.5) * 100, abs=1e-9)
    assert row["z"][0] == pytest.approx((81.5 - 80.0) / grid.std(ddof=1), rel=1e-9)
    assert (p5, p95) == pytest.approx((62.0, 98.0), abs=1e-9)
    assert out["rows"]["Ideal"]["inside_5_95"][0] is False                 # 98.5 > 98.0
    assert out["rows"]["Prot. 1"]["inside_5_95"] == [True, True, True]
    assert out["rows"]["Prot. 3"]["inside_5_95"] == [True, True, False]     # 1374.3 > 14 * 98.0
    assert out["covers_all_prototypes"] is False
    protos = np.array([TABLE8_HZ[p] for p in PROTOTYPES])
    assert np.allclose(out["prototype_scatter"]["std"], protos.std(0, ddof=1), rtol=1e-12)


def test_bad_tolerances_are_user_errors():
    with pytest.raises(InvalidRequestError, match="clamp range"):
        Tolerances(clamp_range=(1e9, 1e13))                          # below the effect's bound 1e11
    with pytest.raises(InvalidRequestError, match="at least two measurements"):
        Tolerances(measured={("patch_thickness", "thickness"): (0.5e-3,)})
    with pytest.raises(InvalidRequestError, match="unknown effect"):
        Tolerances(measured={("wing", "span"): (1.0, 2.0)})
    with pytest.raises(InvalidRequestError, match="at least 2 samples"):
        _run(1)


@pytest.mark.slow
def test_real_run_on_thesis_plate(tmp_path, capsys):
    """`avc tolerance models/thesis_plate.toml` (30 samples per scenario, local dask cluster of 2).

    Checked: the output files; the coarse mesh corrected at the centre is within 0.5 % of the model's
    mesh at the check samples (docs/tolerance.md); the dimensions alone move f1 by about 1 Hz (std
    between 0.3 and 3 Hz), far less than the prototypes' scatter (9.2 Hz, Table 8) and never down to
    prototype 1 (67.9 Hz); with the clamp range of the fitted prototypes the spread of f1 grows beyond
    that of the dimensions alone and its range reaches below 82.3 Hz (the adjusted model, Table 8).
    """
    from avc.cli import main
    out = tmp_path / "mc"
    code = main(["tolerance", PLATE, "--samples", "30", "--seed", "3", "--workers", "2", "--out", str(out),
                 "--json"])
    assert code == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads((out / "results.json").read_text())
    assert printed == saved
    assert {p.name for p in out.iterdir()} == {"results.json", "samples.csv", "tolerance.md", "tolerance.png",
                                               ".avc-folder.json"}        # the marker of a folder avc wrote
    assert len((out / "samples.csv").read_text().splitlines()) == 1 + 2 * 30
    dims, clamp = saved["scenarios"]["dimensions"], saved["scenarios"]["dimensions+clamp"]
    for sc in (dims, clamp):
        assert max(sc["mesh_check_max_rel_error"]) < 5e-3
        assert set(sc["table8"]["rows"]) == set(TABLE8_HZ)
    assert 0.3 < dims["stats_hz"]["std"][0] < 3.0
    assert dims["stats_hz"]["min"][0] > 67.9 and not dims["table8"]["covers_all_prototypes"]
    assert clamp["stats_hz"]["std"][0] > 2 * dims["stats_hz"]["std"][0]
    assert clamp["stats_hz"]["p5"][0] < 82.3 < dims["stats_hz"]["p5"][0]
    # each prototype from its own dimensions: f1 > 15 % above Table 8 with the ideal clamp, within 7 % of it
    # with its own fitted clamp (5.7 % at most in the 400-sample run of docs/tolerance.md)
    for label in PROTOTYPES:
        f1 = TABLE8_HZ[label][0]
        assert dims["prototypes_as_measured_hz"][label][0] > 1.15 * f1
        assert abs(clamp["prototypes_as_measured_hz"][label][0] / f1 - 1) < 0.07
