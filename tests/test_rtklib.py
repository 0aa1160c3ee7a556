"""RTKLIB .pos reader: lines in RTKLIB's own layout (src/solution.c outsolheads/outpos/outecef
formats) with known values; xyz files made from known NED values with pymap3d as the peer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pymap3d
import pytest

from ingest import ClockKind, IngestError, WarningKind, detect_format, read_log
from ingest.flightlog import AltitudeDatum, FlightLog
from ingest.text.write.rtklib import write

LEGEND = "Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp,ns=# of satellites"
LLH_TITLE = (
    "latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)  sdne(m)"
    "  sdeu(m)  sdun(m) age(s)  ratio"
)
VEL_TITLE = (
    "    vn(m/s)    ve(m/s)    vu(m/s)      sdvn     sdve     sdvu    sdvne    sdveu    sdvun"
)
XYZ_TITLE = (
    "     x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   sdy(m)   sdz(m)  sdxy(m)"
    "  sdyz(m)  sdzx(m) age(s)  ratio"
)
#: 2024/03/01 10:00:00 GPST = week 2303, tow 468000 s (a Friday)
T0_GPS_NS = (2303 * 604800 + 468000) * 10**9


ELLIPSOIDAL = "lat/lon/height=WGS84/ellipsoidal"


def _pos(tmp: Path, body: list[str], *, system: str = "GPST", title: str = LLH_TITLE,
         legend: str = ELLIPSOIDAL, name: str = "a.pos") -> Path:  # fmt: skip
    p = tmp / name
    head = [
        "% program   : RTKPOST ver.2.4.3 b34",
        "% pos mode  : kinematic",
        f"% ({legend},{LEGEND})",
        f"%  {system:<23}{title}",
    ]
    p.write_text("\n".join(head + body) + "\n")
    return p


def _llh_line(t: str, lat: float, lon: float, h: float, q: int, sd: tuple[float, ...],
              vel: tuple[float, ...] | None = None) -> str:  # fmt: skip
    s = f"{t} {lat:14.9f} {lon:14.9f} {h:10.4f} {q:3d} {8:3d}"
    s += "".join(f" {v:8.4f}" for v in sd) + f" {0.2:6.2f} {3.4:6.1f}"
    if vel is not None:
        s += "".join(f" {v:10.5f}" for v in vel[:3]) + "".join(f" {v:8.5f}" for v in vel[3:])
    return s


def test_llh_gpst_values_sigmas_velocity(tmp_path: Path) -> None:
    sd = (0.004, 0.003, 0.010, 0.001, -0.002, 0.003)  # sdn sde sdu sdne sdeu sdun
    vel = (1.0, 2.0, -0.5, 0.01, 0.02, 0.03, 0.0, 0.0, 0.0)
    body = [
        _llh_line("2024/03/01 10:00:00.000", 35.123456789, 139.123456789, 45.1234, 1, sd, vel),
        _llh_line("2024/03/01 10:00:00.200", -0.5, -0.25, -12.0, 2, sd, vel),
        _llh_line("2024/03/01 10:00:00.400", 35.0, 139.0, 45.0, 5, sd, vel),
        _llh_line("2024/03/01 10:00:00.600", 35.0, 139.0, 45.0, 6, sd, vel),
    ]
    p = _pos(tmp_path, body, title=LLH_TITLE + VEL_TITLE)
    assert detect_format(p) == "rtklib"
    log = read_log(p)
    g = log.gnss
    assert g is not None and log.ins is None
    assert g.clock is ClockKind.GPS and g.clock_id == "gps"
    assert g.alt_datum is AltitudeDatum.ELLIPSOID
    df = g.data
    assert df["t_ns"].tolist() == [T0_GPS_NS + k * 200_000_000 for k in range(4)]
    assert (df["t_gps_ns"] == df["t_ns"]).all()
    assert df["lat_deg"].iloc[0] == pytest.approx(35.123456789, abs=1e-12)
    assert df["lon_deg"].iloc[1] == pytest.approx(-0.25, abs=1e-12)
    assert df["alt_m"].iloc[1] == pytest.approx(-12.0)
    assert df["fix_type"].tolist() == [6, 5, 3, 8]  # fix, float, single, ppp
    assert df["sigma_n_m"].iloc[0] == pytest.approx(0.004)
    assert df["sigma_e_m"].iloc[0] == pytest.approx(0.003)
    assert df["sigma_h_m"].iloc[0] == pytest.approx(np.sqrt((0.004**2 + 0.003**2) / 2))
    assert df["sigma_v_m"].iloc[0] == pytest.approx(0.010)
    assert df["cov_ne_m2"].iloc[0] == pytest.approx(0.001**2)  # signed square of sdne
    assert df["vel_d_mps"].iloc[0] == pytest.approx(0.5)  # vu = -0.5 up
    assert df["vel_n_mps"].iloc[0] == pytest.approx(1.0)
    assert df["sigma_vel_mps"].iloc[0] == pytest.approx(np.sqrt((1e-4 + 4e-4 + 9e-4) / 3))
    assert df["num_sats"].iloc[0] == 8 and df["diff_age_s"].iloc[0] == pytest.approx(0.2)
    assert log.sources[0].details["time_system"] == "GPST"
    assert "fix 1" in log.sources[0].details["solution_quality"]


def test_week_tow_equals_calendar_and_utc_is_utc(tmp_path: Path) -> None:
    sd = (0.01,) * 3 + (0.0,) * 3
    cal = _pos(tmp_path, [_llh_line("2024/03/01 10:00:00.000", 35, 139, 45, 1, sd)], name="c")
    wk = _pos(tmp_path, [_llh_line("2303 468000.000", 35, 139, 45, 1, sd)], name="w")
    assert read_log(cal).gnss.t_ns.tolist() == read_log(wk).gnss.t_ns.tolist() == [T0_GPS_NS]  # type: ignore[union-attr]
    # the same instant in UTC: GPST - 18 s (2024), calendar reading -> UNIX ns
    utc = _pos(tmp_path, [_llh_line("2024/03/01 09:59:42.000", 35, 139, 45, 1, sd)],
               system="UTC", name="u")  # fmt: skip
    g = read_log(utc).gnss
    assert g is not None and g.clock is ClockKind.UTC and "t_gps_ns" not in g.data
    assert g.t_ns[0] == 1709287182 * 10**9  # 2024-03-01T09:59:42Z
    utc_wk = _pos(tmp_path, [_llh_line("2303 467982.000", 35, 139, 45, 1, sd)],
                  system="UTC", name="uw")  # fmt: skip
    assert read_log(utc_wk).gnss.t_ns[0] == g.t_ns[0]  # type: ignore[union-attr]


def test_xyz_against_pymap3d(tmp_path: Path) -> None:
    lat, lon, h = 48.8583, 2.2945, 130.25
    x, y, z = pymap3d.geodetic2ecef(lat, lon, h)
    # a NED covariance with cross terms, rotated to ECEF (Σe = Cᵀ Σn C)
    cn = np.array([[4e-4, 1e-4, 0.0], [1e-4, 9e-4, -2e-4], [0.0, -2e-4, 2.5e-3]])
    phi, lam = np.radians(lat), np.radians(lon)
    c_ne = np.array(
        [
            [-np.sin(phi) * np.cos(lam), -np.sin(phi) * np.sin(lam), np.cos(phi)],
            [-np.sin(lam), np.cos(lam), 0.0],
            [-np.cos(phi) * np.cos(lam), -np.cos(phi) * np.sin(lam), -np.sin(phi)],
        ]
    )
    ce = c_ne.T @ cn @ c_ne

    def sq(v: float) -> float:
        return float(np.sign(v) * np.sqrt(abs(v)))

    sd = [np.sqrt(ce[0, 0]), np.sqrt(ce[1, 1]), np.sqrt(ce[2, 2])]
    sd += [sq(ce[0, 1]), sq(ce[1, 2]), sq(ce[2, 0])]
    vx, vy, vz = pymap3d.enu2uvw(-5.0, 10.0, -1.0, lat, lon)  # NED (10, -5, 1)
    line = f"2303 468000.000 {x:14.4f} {y:14.4f} {z:14.4f} {2:3d} {9:3d}"
    line += "".join(f" {v:8.6f}" for v in sd) + f" {1.0:6.2f} {0.0:6.1f}"
    line += f" {vx:10.5f} {vy:10.5f} {vz:10.5f}" + "".join(f" {0.01:8.5f}" for _ in range(3))
    line += "".join(f" {0.0:8.5f}" for _ in range(3))
    p = _pos(tmp_path, [line], title=XYZ_TITLE + VEL_TITLE.replace("vn(", "vx(")
             .replace("ve(", "vy(").replace("vu(", "vz("), legend="x/y/z-ecef=WGS84")  # fmt: skip
    g = read_log(p).gnss
    assert g is not None and g.alt_datum is AltitudeDatum.ELLIPSOID
    r = g.data.iloc[0]
    assert r["lat_deg"] == pytest.approx(lat, abs=1e-9)
    assert r["lon_deg"] == pytest.approx(lon, abs=1e-9)
    assert r["alt_m"] == pytest.approx(h, abs=2e-4)
    assert r["sigma_n_m"] == pytest.approx(0.02, rel=1e-3)
    assert r["sigma_e_m"] == pytest.approx(0.03, rel=1e-3)
    assert r["sigma_v_m"] == pytest.approx(0.05, rel=1e-3)
    assert r["cov_ne_m2"] == pytest.approx(1e-4, rel=1e-2)
    assert [r["vel_n_mps"], r["vel_e_mps"], r["vel_d_mps"]] == pytest.approx(
        [10.0, -5.0, 1.0], abs=1e-4
    )
    assert r["fix_type"] == 5


def test_dms_comma_and_bad_lines(tmp_path: Path) -> None:
    title = LLH_TITLE.replace("latitude(deg)", "latitude(d'\")").replace(
        "longitude(deg)", "longitude(d'\")"
    )
    sd = "   0.0100   0.0100   0.0200   0.0000   0.0000   0.0000   0.00    0.0"
    body = [
        "2024/03/01 10:00:00.000  -0 30 00.00000  139 07 30.00000  45.0000   1   8" + sd,
        "2024/03/01 10:00:01.000  35 xx 00.00000  139 07 30.00000  45.0000   1   8" + sd,
        "2024/03/01 10:00:02.0",
        "2024/03/01 10:00:03.000  -35 21 45.00000  149 10 00.00000 600.0000   1   8" + sd,
    ]
    p = _pos(tmp_path, body, title=title, legend="lat/lon/height=WGS84/geodetic")
    log = read_log(p)
    g = log.gnss
    assert g is not None and g.alt_datum is AltitudeDatum.MSL
    assert g.data["lat_deg"].tolist() == pytest.approx([-0.5, -(35 + 21 / 60 + 45 / 3600)])
    assert g.data["lon_deg"].tolist() == pytest.approx([139.125, 149 + 10 / 60])
    (w,) = [w for w in log.warnings if w.kind is WarningKind.UNDECODABLE]
    assert w.count == 2 and w.index == 6  # line 6: the 2nd data line, after 4 header lines
    comma = tmp_path / "c.pos"
    comma.write_text(
        f"%  GPST,{LLH_TITLE}\n2303,468000.000,35.0,139.0,45.0,1,8,0.01,0.01,0.02,0,0,0,0,0\n"
    )
    assert read_log(comma).gnss.data["lat_deg"].iloc[0] == 35.0  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"system": "JST"}, r"a\.pos: RTKLIB time system JST .* not supported"),
        ({"legend": "lat/lon/height=Tokyo/ellipsoidal"}, r"datum 'Tokyo' is not supported"),
    ],
)
def test_errors(tmp_path: Path, kw: dict[str, str], match: str) -> None:
    sd = (0.01,) * 3 + (0.0,) * 3
    p = _pos(tmp_path, [_llh_line("2024/03/01 10:00:00.000", 35, 139, 45, 1, sd)], **kw)
    with pytest.raises(IngestError, match=match):
        read_log(p)


def test_no_header_is_gpst_with_warning_and_other_text_is_not_rtklib(tmp_path: Path) -> None:
    sd = (0.01,) * 3 + (0.0,) * 3
    p = tmp_path / "bare.txt"
    p.write_text(
        "\n".join(_llh_line(f"2024/03/01 10:00:0{k}.000", 35, 139, 45, 1, sd) for k in range(3))
        + "\n"
    )
    assert detect_format(p) == "rtklib"
    log = read_log(p)
    assert log.gnss is not None and log.gnss.t_ns[0] == T0_GPS_NS
    assert any("assumed GPST" in w.message for w in log.warnings)
    other = tmp_path / "notes.txt"
    other.write_text("flight notes\n2024/03/01 pilot: J. Doe\n")
    with pytest.raises(IngestError, match="matches no supported format"):
        detect_format(other)


def test_writer_round_trip(tmp_path: Path) -> None:
    sd = (0.004, 0.003, 0.010, 0.0, 0.0, 0.0)
    vel = (1.0, 2.0, -0.5, 0.01, 0.01, 0.01, 0.0, 0.0, 0.0)
    src = _pos(tmp_path, [
        _llh_line(f"2024/03/01 10:00:0{k}.{k}00", 35 + k * 1e-6, 139, 45, 1 + k, sd, vel)
        for k in range(4)
    ], title=LLH_TITLE + VEL_TITLE)  # fmt: skip
    a = read_log(src)
    out = tmp_path / "b.pos"
    write(a, out)
    b: FlightLog = read_log(out)
    assert a.gnss is not None and b.gnss is not None
    for c in ("t_ns", "fix_type", "lat_deg", "vel_d_mps", "sigma_h_m", "sigma_v_m"):
        np.testing.assert_allclose(b.gnss.data[c], a.gnss.data[c], rtol=1e-9, atol=1e-9)
