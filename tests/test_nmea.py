"""NMEA 0183 reader: values against pynmea2 (a peer decoder) and the standard's fields; bad
checksums, a midnight roll-over, recorder prefixes, writer round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pynmea2
import pytest

from ingest import ClockKind, MissingStreamError, WarningKind, detect_format, read_log
from ingest.flightlog import AltitudeDatum
from ingest.text.nmea_fields import checksum
from ingest.text.write.nmea import write

#: 2024-03-01T23:59:59Z in UNIX s (the last second before the roll-over)
T_2359 = 1709337599


def s(body: str) -> str:
    return f"${body}*{checksum(body):02X}"


def gga(tod: str, lat: str = "3507.4073456", lon: str = "13907.4073456", q: int = 4) -> str:
    return s(f"GNGGA,{tod},{lat},N,{lon},E,{q},12,0.8,45.123,M,39.000,M,1.0,0001")


def _log(tmp: Path, lines: list[str], name: str = "a.nmea") -> Path:
    p = tmp / name
    p.write_text("\r\n".join(lines) + "\r\n")
    return p


def test_values_equal_pynmea2_and_midnight_rollover(tmp_path: Path) -> None:
    lines = [
        gga("235959.60"),
        s("GNGST,235959.60,0.5,0.02,0.01,30.0,0.012,0.015,0.030"),
        s("GNRMC,235959.60,A,3507.4073456,N,13907.4073456,E,10.0,90.0,010324,,,D"),
        gga("235959.80", lat="3507.4080000"),
        s("GNVTG,45.0,T,,M,,N,36.0,K,D"),
        gga("000000.00", lat="3507.4090000", q=5),
        gga("000000.20", lat="3507.4100000", q=1),
    ]
    p = _log(tmp_path, lines)
    assert detect_format(p) == "nmea"
    log = read_log(p)
    g = log.gnss
    assert g is not None and g.clock is ClockKind.UTC and log.ins is None
    assert g.alt_datum is AltitudeDatum.ELLIPSOID  # GGA states a geoid separation
    t0 = T_2359 * 10**9 + 600_000_000
    assert g.t_ns.tolist() == [t0, t0 + 200_000_000, t0 + 400_000_000, t0 + 600_000_000]
    peer = [pynmea2.parse(ln) for ln in lines if "GGA" in ln]
    np.testing.assert_allclose(g.data["lat_deg"], [m.latitude for m in peer], rtol=0, atol=1e-12)
    np.testing.assert_allclose(g.data["lon_deg"], [m.longitude for m in peer], rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        g.data["alt_m"], [m.altitude + float(m.geo_sep) for m in peer], atol=1e-9
    )
    assert g.data["num_sats"].tolist() == [int(m.num_sats) for m in peer]
    assert g.data["fix_type"].tolist() == [6, 6, 5, 3]  # RTK fixed, fixed, float, GPS
    gst = pynmea2.parse(lines[1])
    assert g.data["sigma_n_m"].iloc[0] == pytest.approx(gst.std_dev_latitude)
    assert g.data["sigma_e_m"].iloc[0] == pytest.approx(gst.std_dev_longitude)
    assert g.data["sigma_v_m"].iloc[0] == pytest.approx(gst.std_dev_altitude)
    rmc = pynmea2.parse(lines[2])
    assert g.data["vel_e_mps"].iloc[0] == pytest.approx(rmc.spd_over_grnd * 1852 / 3600)
    assert g.data["vel_n_mps"].iloc[0] == pytest.approx(0.0, abs=1e-12)
    # VTG: 36 km/h at 45° true, joined to the GGA before it
    assert g.data["vel_n_mps"].iloc[1] == pytest.approx(10 / np.sqrt(2))
    assert g.data["vel_e_mps"].iloc[1] == pytest.approx(10 / np.sqrt(2))
    assert np.isnan(g.data["vel_n_mps"].iloc[2])


def test_bad_checksum_counted_and_kept_the_rest(tmp_path: Path) -> None:
    good = [gga(f"1200{k:02d}.00") for k in range(5)]
    bad = good[2][:-2] + ("00" if not good[2].endswith("00") else "01")
    lines = [s("GNZDA,120000.00,01,03,2024,00,00"), good[0], good[1], bad, good[3], good[4]]
    lines.insert(3, "$GNGGA,120002.50,3507.4,N,13907.4,E,1,05,1.0,45.0,M,,M,,")  # no checksum
    log = read_log(_log(tmp_path, lines))
    g = log.gnss
    assert g is not None and len(g) == 5  # 4 good + the one without checksum
    (crc,) = [w for w in log.warnings if w.kind is WarningKind.CRC]
    assert crc.count == 1 and crc.index == 5
    assert any("no checksum" in w.message for w in log.warnings)
    assert g.alt_datum is AltitudeDatum.MSL  # one GGA without separation: MSL for all
    assert g.t_ns[0] == 1709294400 * 10**9  # ZDA: 2024-03-01T12:00:00Z


def test_zda_date_and_recorder_prefix_link(tmp_path: Path) -> None:
    lines = [
        "1709294400.125 " + s("GPZDA,120000.00,01,03,2024,00,00"),
        "1709294400.130 " + gga("120000.00"),
        "2024-03-01T12:00:01.130Z " + gga("120001.00"),
        "1709294402.131 " + gga("120002.00"),
    ]
    log = read_log(_log(tmp_path, lines))
    g = log.gnss
    assert g is not None
    assert g.t_ns.tolist() == [(1709294400 + k) * 10**9 for k in range(3)]  # 12:00:00Z
    (link,) = log.clock_links
    assert link.to_clock is ClockKind.RECORDER and link.from_id == g.clock_id
    assert (link.t_to_ns - link.t_from_ns).tolist() == [130_000_000, 130_000_000, 131_000_000]


def test_no_date_is_an_error_unless_recorder_stamps(tmp_path: Path) -> None:
    p = _log(tmp_path, [gga("120000.00"), gga("120001.00")])
    with pytest.raises(MissingStreamError, match=r"a\.nmea: no date: no RMC or ZDA"):
        read_log(p)
    q = _log(tmp_path, ["1709294400.1 " + gga("120000.00"), "1709294401.1 " + gga("120001.00")],
             name="b.nmea")  # fmt: skip
    assert read_log(q).gnss.t_ns[0] == 1709294400 * 10**9  # type: ignore[union-attr]


def test_writer_round_trip(tmp_path: Path) -> None:
    lines = [s("GNZDA,235959.00,01,03,2024,00,00")]
    for k in range(4):
        lines += [
            gga(f"{'235959' if k < 2 else '000000'}.{(k % 2) * 5}0", lat=f"350{k}.1234567"),
            s(f"GNGST,{'235959' if k < 2 else '000000'}.{(k % 2) * 5}0,,,,,0.012,0.015,0.030"),
            s(f"GNRMC,{'235959' if k < 2 else '000000'}.{(k % 2) * 5}0,A,350{k}.1234567,N,"
              f"13907.4073456,E,10.0,30.0,{'010324' if k < 2 else '020324'},,,D"),
        ]  # fmt: skip
    a = read_log(_log(tmp_path, lines))
    out = tmp_path / "w.nmea"
    write(a, out)
    b = read_log(out)
    assert a.gnss is not None and b.gnss is not None and len(a.gnss) == 4
    for c in ("t_ns", "fix_type", "lat_deg", "lon_deg", "alt_m", "vel_n_mps", "sigma_h_m"):
        np.testing.assert_allclose(b.gnss.data[c], a.gnss.data[c], rtol=0, atol=1e-7)
    for ln in out.read_text().splitlines():
        pynmea2.parse(ln, check=True)  # the peer accepts every sentence and checksum
