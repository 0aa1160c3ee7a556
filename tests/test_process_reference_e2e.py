"""End to end with the references test departments have: an INS DataFlash ``.bin`` with an
RTKLIB ``.pos`` (GPST) or an NMEA log (receiver UTC) as the reference, both written by
``write_flight`` (``navcert simulate --formats ...,rtklib,nmea``) from one seeded simulated
flight on two recorders; estimates within 3σ of the simulator's truth."""

from __future__ import annotations

from pathlib import Path

import pytest

from ingest import read_log
from navbase.units import MPS2_TO_UG, RAD_PER_S_TO_DEG_PER_H, RAD_TO_ARCSEC
from navcert.pipeline import ProcessOptions, process_flight

pytestmark = pytest.mark.slow

NAMES = ("gyro_drift_n", "gyro_drift_e", "accel_bias_n", "accel_bias_e")
NAMES += ("tilt_n_final", "tilt_e_final")


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, float]]:
    from sim import SimConfig, simulate, write_flight

    f = simulate(
        SimConfig(profile="racetrack", duration_s=1200, seed=12, imu_rate_hz=50,
                  ins_rate_hz=10, gnss_rate_hz=5)
    )  # fmt: skip
    d = tmp_path_factory.mktemp("ref")
    write_flight(f, d, formats=("dataflash", "dataflash"), split=True,
                 gnss_formats=("rtklib", "nmea"), imu=False)  # fmt: skip
    e = f.truth.errors
    truth = {
        "gyro_drift_n": float(e["gyro_drift_n_radps"].mean()) * RAD_PER_S_TO_DEG_PER_H,
        "gyro_drift_e": float(e["gyro_drift_e_radps"].mean()) * RAD_PER_S_TO_DEG_PER_H,
        "accel_bias_n": float(e["accel_bias_n_mps2"].mean()) * MPS2_TO_UG,
        "accel_bias_e": float(e["accel_bias_e_mps2"].mean()) * MPS2_TO_UG,
        "tilt_n_final": float(e["tilt_n_rad"].iloc[-1]) * RAD_TO_ARCSEC,
        "tilt_e_final": float(e["tilt_e_rad"].iloc[-1]) * RAD_TO_ARCSEC,
    }
    return d, truth


@pytest.mark.parametrize("ref", ["flight_gnss.pos", "flight_gnss.nmea"])
def test_bin_ins_with_text_reference(
    flight: tuple[Path, dict[str, float]], ref: str, tmp_path: Path
) -> None:
    d, truth = flight
    g = read_log(d / ref).gnss
    assert g is not None and len(g) == pytest.approx(1200 * 5, rel=0.01)
    out = tmp_path / "out"
    outcome = process_flight(d / "flight_ins.bin", d / ref, out,
                             options=ProcessOptions(pdf=False, model="3d"))  # fmt: skip
    rep = outcome.report
    fmts = {i["format"] for i in rep["inputs"]}
    assert fmts == {"dataflash", "rtklib" if ref.endswith(".pos") else "nmea"}
    z = {n: (rep["estimates"][n]["value"] - truth[n]) / rep["estimates"][n]["sigma"] for n in NAMES}
    print(ref, {k: round(v, 2) for k, v in z.items()})
    assert all(abs(v) <= 3.0 for v in z.values()), z
    assert outcome.exit_code in (0, 1, 2)
