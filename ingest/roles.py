"""Which messages or topics feed each role: the user's choice, passed to every reader.

A leaf module (it imports only :mod:`ingest.flightlog`): the registry hands a
:class:`RoleOverrides` to the reader it imports, and every reader imports the class from
here, so that no reader imports the registry back.
"""

from __future__ import annotations

from dataclasses import dataclass

from ingest.flightlog import Role


@dataclass(frozen=True, slots=True)
class RoleOverrides:
    """User choices of which messages/topics feed each role; ``None`` keeps the format default.

    For DataFlash/tlog the names are message types (``"XKF1"``, ``"GPS2_RAW"``); for ROS and
    MCAP they are topics (``"/fix"``). Several names may form one role (a ROS INS assembled
    from a NavSatFix, an Odometry and an Imu topic).

    ``read_imu`` False leaves the raw IMU unread: its messages are not decoded, ``FlightLog.imu``
    is None and nothing is said about it (``navcert process``, whose stages never use it, sets
    it unless an IMU is named).
    """

    ins: tuple[str, ...] | None = None
    gnss: tuple[str, ...] | None = None
    imu: tuple[str, ...] | None = None
    read_imu: bool = True

    def for_role(self, role: Role) -> tuple[str, ...] | None:
        return {Role.INS: self.ins, Role.GNSS: self.gnss, Role.IMU: self.imu}[role]

    def unread(self, role: Role) -> bool:
        """True when ``role``'s messages are to be left unread (the raw IMU, ``read_imu``
        False): a reader then chooses no message for it."""
        return role is Role.IMU and not self.read_imu
