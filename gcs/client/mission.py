"""The mission protocol, client side: upload, download and clear with the spec's timeouts and retries.

Items travel as MISSION_ITEM_INT (items 0…n-1; home is not item 0). Positions are
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT by default: ``x``/``y`` latitude/longitude in degE7, ``z`` metres
above home.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from flightkit.transport import mavlink
from gcs.client.connection import GCS_SYSTEM_ID, Connection, Subscription
from gcs.client.errors import GcsTimeoutError, MissionRefusedError

MISSION_TYPE = mavlink.MAV_MISSION_TYPE_MISSION
LOCAL_FRAMES = frozenset(
    {mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_ENU, mavlink.MAV_FRAME_LOCAL_OFFSET_NED}
)


def xy_scale(frame: int) -> float:
    """MISSION_ITEM_INT x/y units per degree (global frames, 1e7) or per metre (local frames, 1e4)."""
    return 1e4 if frame in LOCAL_FRAMES else 1e7


@dataclass(frozen=True)
class MissionItem:
    """One mission item as MISSION_ITEM_INT carries it (``x``/``y`` scaled integers, ``z`` float)."""

    command: int
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: bool = True

    @classmethod
    def at(
        cls,
        command: int,
        lat_deg: float,
        lon_deg: float,
        alt_rel_m: float,
        params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    ) -> MissionItem:
        """A position item at (lat°, lon°) and ``alt_rel_m`` above home."""
        return cls(command, params=params, x=round(lat_deg * 1e7), y=round(lon_deg * 1e7), z=alt_rel_m)

    @property
    def lat_deg(self) -> float:
        """Latitude (degrees) for global frames."""
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        """Longitude (degrees) for global frames."""
        return self.y / 1e7

    @classmethod
    def from_message(cls, msg: mavlink.MAVLink_message) -> MissionItem:
        """From a received MISSION_ITEM_INT."""
        params = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4))
        return cls(msg.command, msg.frame, params, msg.x, msg.y, float(msg.z), bool(msg.autocontinue))


class MissionClient:
    """Mission transfers with the vehicle of ``connection``.

    ``timeout_s`` is the wall-clock wait for each answer, ``retries`` the re-sends before giving up.
    """

    def __init__(self, connection: Connection, timeout_s: float = 1.5, retries: int = 5) -> None:
        self._connection = connection
        self.timeout_s = timeout_s
        self.retries = retries

    async def upload(self, items: Sequence[MissionItem]) -> None:
        """Replace the vehicle's mission; :class:`MissionRefusedError` with the vehicle's code if refused."""
        system, component = self._connection.target
        mav = self._connection.mav

        def send_count() -> None:
            mav.mission_count_send(system, component, len(items), MISSION_TYPE)

        def send_item(seq: int) -> None:
            it = items[seq]
            head = (system, component, seq, it.frame, it.command, 0, int(it.autocontinue))  # 0: not current
            mav.mission_item_int_send(*head, *it.params, it.x, it.y, it.z, MISSION_TYPE)

        resend: Callable[[], None] = send_count
        sent: int | None = None  # the item last sent
        with self._subscribe("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK") as inbox:
            resend()
            tries = 1
            while True:
                try:
                    msg = await self._next(inbox)
                except GcsTimeoutError:
                    if tries > self.retries:
                        raise GcsTimeoutError(f"mission upload: no answer after {tries} tries") from None
                    tries += 1
                    resend()
                    continue
                if msg.get_type() == "MISSION_ACK":
                    if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                        raise MissionRefusedError("upload", msg.type, sent)
                    return
                if msg.seq < len(items):
                    seq = sent = msg.seq
                    resend = lambda seq=seq: send_item(seq)  # noqa: E731
                    resend()
                    tries = 1

    async def download(self) -> list[MissionItem]:
        """Read the vehicle's mission."""
        system, component = self._connection.target
        mav = self._connection.mav
        with self._subscribe("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK") as inbox:
            count_msg = await self._request(
                inbox,
                "download",
                lambda: mav.mission_request_list_send(system, component, MISSION_TYPE),
                lambda m: m.get_type() == "MISSION_COUNT",
            )
            items = []
            for seq in range(count_msg.count):
                msg = await self._request(
                    inbox,
                    "download",
                    lambda seq=seq: mav.mission_request_int_send(system, component, seq, MISSION_TYPE),
                    lambda m, seq=seq: m.get_type() == "MISSION_ITEM_INT" and m.seq == seq,
                )
                items.append(MissionItem.from_message(msg))
            mav.mission_ack_send(system, component, mavlink.MAV_MISSION_ACCEPTED, MISSION_TYPE)
        return items

    async def clear(self) -> None:
        """Delete the vehicle's mission."""
        system, component = self._connection.target
        mav = self._connection.mav
        with self._subscribe("MISSION_ACK") as inbox:
            await self._request(
                inbox,
                "clear",
                lambda: mav.mission_clear_all_send(system, component, MISSION_TYPE),
                lambda m: m.type == mavlink.MAV_MISSION_ACCEPTED,
            )

    def _subscribe(self, *types: str) -> Subscription:
        return self._connection.subscribe(*types)

    async def _next(self, inbox: Subscription) -> mavlink.MAVLink_message:
        """The next mission message addressed to us, for the plain mission (not fence / rally)."""
        while True:
            msg = await inbox.get(self.timeout_s)
            if msg.target_system in (0, GCS_SYSTEM_ID) and msg.mission_type == MISSION_TYPE:
                return msg

    async def _request(
        self,
        inbox: Subscription,
        operation: str,
        send: Callable[[], None],
        accept: Callable[[mavlink.MAVLink_message], bool],
    ) -> mavlink.MAVLink_message:
        """Send, wait for an accepted answer, re-send on timeout; a MISSION_ACK error raises."""
        for _ in range(self.retries + 1):
            send()
            try:
                while True:
                    msg = await self._next(inbox)
                    if accept(msg):
                        return msg
                    if msg.get_type() == "MISSION_ACK" and msg.type != mavlink.MAV_MISSION_ACCEPTED:
                        raise MissionRefusedError(operation, msg.type)
            except GcsTimeoutError:
                continue
        raise GcsTimeoutError(f"mission {operation}: no answer after {self.retries + 1} tries")
