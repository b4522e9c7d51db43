"""A vehicle-side MAVLink peer for the client's protocol tests.

It is a real pymavlink endpoint on a real UDP socket that answers the mission, command and parameter
protocols message by message as a vehicle must, and can be told to lose or refuse chosen messages.
It is a protocol counterpart, not a model of the autopilot: it does not fly.
"""

from __future__ import annotations

import asyncio
import struct
from dataclasses import dataclass, field

from flightkit.addresses import LinkAddress
from flightkit.transport import MavlinkUdp, mavlink

GCS_ID = 255


@dataclass
class PeerParam:
    value: float
    param_type: int
    min_value: float
    max_value: float


@dataclass
class VehiclePeer:
    """Answers a GCS as system 1, component 1 on ``address`` (udpout to the GCS, or udpin awaiting it)."""

    address: LinkAddress
    heartbeat_period_s: float = 0.05
    bytewise_params: bool = False
    params: dict[str, PeerParam] = field(
        default_factory=lambda: {
            "CTRL_TYPE": PeerParam(1, mavlink.MAV_PARAM_TYPE_INT32, 0, 1),
            "NAV_ACC_RAD": PeerParam(1.0, mavlink.MAV_PARAM_TYPE_REAL32, 0.1, 10.0),
            "MPC_XY_P": PeerParam(0.95, mavlink.MAV_PARAM_TYPE_REAL32, 0.0, 5.0),
        }
    )
    mission: list[mavlink.MAVLink_message] = field(default_factory=list)
    drop_first: dict[str, int] = field(default_factory=dict)  # message type -> how many to ignore
    refuse_item: tuple[int, int] | None = None  # (seq, MAV_MISSION_RESULT) to answer that item with
    deny: dict[int, tuple[int, str]] = field(default_factory=dict)  # command -> (MAV_RESULT, STATUSTEXT)
    chunks_before_ack: int | None = None  # of a denial's STATUSTEXT chunks, this many precede the ACK
    received: list[mavlink.MAVLink_message] = field(default_factory=list)
    received_at_s: list[float] = field(default_factory=list)  # the vehicle clock at each of ``received``
    sending_heartbeats: bool = True
    home: tuple[float, float, float] | None = None  # (lat°, lon°, alt m AMSL): also send HOME_POSITION
    prearm_ok: bool = True  # the SYS_STATUS pre-arm bit, sent along with HOME_POSITION
    silence_after: int | None = None  # stop heartbeats once this command has been acknowledged
    boot_s: float = 60.0  # the vehicle clock (ATTITUDE.time_boot_ms): starts here, runs with the wall clock

    async def start(self) -> None:
        self.link = await MavlinkUdp.open(
            self.address, 1, 1, on_message=lambda msg, _l: self._on_message(msg)
        )
        self._upload: list[mavlink.MAVLink_message | None] = []
        self._task = asyncio.create_task(self._heartbeats())

    async def stop(self) -> None:
        self._task.cancel()
        await asyncio.gather(self._task, return_exceptions=True)
        self.link.close()

    def of_type(self, msg_type: str) -> list[mavlink.MAVLink_message]:
        return [m for m in self.received if m.get_type() == msg_type]

    async def _heartbeats(self) -> None:
        while True:
            if self.sending_heartbeats:
                self.link.mav.heartbeat_send(
                    mavlink.MAV_TYPE_QUADROTOR,
                    mavlink.MAV_AUTOPILOT_GENERIC,
                    mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    4 << 16 | 3 << 24,
                    mavlink.MAV_STATE_STANDBY,
                )
                if self.home is not None:
                    self._send_status()
                self.link.mav.attitude_send(round(self.boot_s * 1e3), 0, 0, 0, 0, 0, 0)
            await asyncio.sleep(self.heartbeat_period_s)
            self.boot_s = round(self.boot_s + self.heartbeat_period_s, 6)

    def _send_status(self) -> None:
        assert self.home is not None
        lat, lon, alt = self.home
        mav = self.link.mav
        mav.home_position_send(
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0
        )
        health = mavlink.MAV_SYS_STATUS_PREARM_CHECK if self.prearm_ok else 0
        mav.sys_status_send(health, health, health, 0, 12000, -1, 100, 0, 0, 0, 0, 0, 0)

    def _on_message(self, msg: mavlink.MAVLink_message) -> None:
        msg_type = msg.get_type()
        self.received.append(msg)
        self.received_at_s.append(self.boot_s)
        if self.drop_first.get(msg_type, 0) > 0:
            self.drop_first[msg_type] -= 1
            return
        handler = getattr(self, f"_on_{msg_type.lower()}", None)
        if handler is not None:
            handler(msg)

    # mission protocol, vehicle side
    def _on_mission_count(self, msg: mavlink.MAVLink_message) -> None:
        self._upload = [None] * msg.count
        if msg.count == 0:
            self.mission = []
            self.link.mav.mission_ack_send(GCS_ID, 0, mavlink.MAV_MISSION_ACCEPTED, 0)
        else:
            self.link.mav.mission_request_int_send(GCS_ID, 0, 0, 0)

    def _on_mission_item_int(self, msg: mavlink.MAVLink_message) -> None:
        if msg.seq >= len(self._upload):
            return
        if self.refuse_item is not None and self.refuse_item[0] == msg.seq:
            self.link.mav.mission_ack_send(GCS_ID, 0, self.refuse_item[1], 0)
            return
        self._upload[msg.seq] = msg
        missing = [i for i, m in enumerate(self._upload) if m is None]
        if missing:
            self.link.mav.mission_request_int_send(GCS_ID, 0, missing[0], 0)
        else:
            self.mission = list(self._upload)  # type: ignore[arg-type]
            self.link.mav.mission_ack_send(GCS_ID, 0, mavlink.MAV_MISSION_ACCEPTED, 0)

    def _on_mission_request_list(self, msg: mavlink.MAVLink_message) -> None:
        self.link.mav.mission_count_send(GCS_ID, 0, len(self.mission), 0)

    def _on_mission_request_int(self, msg: mavlink.MAVLink_message) -> None:
        if msg.seq < len(self.mission):
            m = self.mission[msg.seq]
            head = (GCS_ID, 0, m.seq, m.frame, m.command, 0, m.autocontinue)
            self.link.mav.mission_item_int_send(
                *head, m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z, 0
            )

    def _on_mission_clear_all(self, msg: mavlink.MAVLink_message) -> None:
        self.mission = []
        self.link.mav.mission_ack_send(GCS_ID, 0, mavlink.MAV_MISSION_ACCEPTED, 0)

    # commands
    def _on_command_long(self, msg: mavlink.MAVLink_message) -> None:
        if msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == 148:
            self.link.mav.command_ack_send(msg.command, mavlink.MAV_RESULT_ACCEPTED, 0, 0, GCS_ID, 0)
            encoding = (
                mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                if self.bytewise_params
                else mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            )
            caps = (
                mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | encoding
            )
            self.link.mav.autopilot_version_send(caps, 1, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)
            return
        if msg.command in self.deny:
            result, text = self.deny[msg.command]
            raw = text.encode()  # in 50-byte chunks sharing an id if longer (MAVLink 2), as the autopilot
            chunks = [raw[i : i + 50] for i in range(0, len(raw), 50)] + ([b""] if len(raw) % 50 == 0 else [])
            text_id = 7 if len(chunks) > 1 else 0
            before = len(chunks) if self.chunks_before_ack is None else self.chunks_before_ack
            for seq, chunk in enumerate(chunks):
                if seq == before:
                    self.link.mav.command_ack_send(msg.command, result, 0, 0, GCS_ID, 0)
                self.link.mav.statustext_send(mavlink.MAV_SEVERITY_CRITICAL, chunk, text_id, seq)
            if before == len(chunks):
                self.link.mav.command_ack_send(msg.command, result, 0, 0, GCS_ID, 0)
            return
        self.link.mav.command_ack_send(msg.command, mavlink.MAV_RESULT_ACCEPTED, 0, 0, GCS_ID, 0)
        if msg.command == self.silence_after:
            self.sending_heartbeats = False

    # parameters
    def _wire(self, p: PeerParam) -> float:
        if self.bytewise_params and p.param_type == mavlink.MAV_PARAM_TYPE_INT32:
            return struct.unpack("<f", struct.pack("<i", int(p.value)))[0]
        return float(p.value)

    def _send_param(self, name: str) -> None:
        names = list(self.params)
        p = self.params[name]
        wire = self._wire(p)
        self.link.mav.param_value_send(name.encode(), wire, p.param_type, len(names), names.index(name))

    def _on_param_request_list(self, msg: mavlink.MAVLink_message) -> None:
        for name in self.params:
            self._send_param(name)

    def _on_param_request_read(self, msg: mavlink.MAVLink_message) -> None:
        names = list(self.params)
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self._send_param(names[msg.param_index])
        elif msg.param_id in self.params:
            self._send_param(msg.param_id)

    def _on_param_set(self, msg: mavlink.MAVLink_message) -> None:
        p = self.params.get(msg.param_id)
        if p is None:
            return
        value = float(msg.param_value)
        if self.bytewise_params and p.param_type == mavlink.MAV_PARAM_TYPE_INT32:
            value = float(struct.unpack("<i", struct.pack("<f", value))[0])
        if p.min_value <= value <= p.max_value:
            p.value = value
        self._send_param(msg.param_id)
