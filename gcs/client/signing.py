"""MAVLink 2 signing from the ground station: SETUP_SIGNING, and the proof that the vehicle took it.

SETUP_SIGNING has no answer of its own. The request is signed as the link signs now (with the current
key, which a keyed vehicle needs), and it is taken once the vehicle's next HEARTBEAT is signed with the
new key (or, for the all-zero key that removes signing, comes unsigned); the link then signs with the
new key. Until then the link keeps its old key, so it still reads the vehicle's refusal.
"""

from __future__ import annotations

import time

from flightkit.signing import Signing, is_no_key
from flightkit.transport import mavlink
from gcs.client.connection import Connection
from gcs.client.errors import GcsTimeoutError, SigningSetupError
from gcs.client.statustext import joined_texts


class SigningClient:
    """Sets the signing key of the vehicle on ``connection``.

    ``wait_s`` (wall) is the wait for a heartbeat that shows the new key, per attempt (the vehicle
    sends one a second); ``retries`` the re-sends after the first.
    """

    def __init__(self, connection: Connection, wait_s: float = 1.5, retries: int = 2) -> None:
        self._connection = connection
        self.wait_s = wait_s
        self.retries = retries

    async def setup(self, key: bytes) -> None:
        """Give the vehicle ``key`` (32 bytes; all zero: stop signing), then sign with it.

        Raises :class:`SigningSetupError` with the vehicle's reason, or when it never showed the key.
        """
        connection = self._connection
        proof = Signing(key)
        removing = is_no_key(key)
        with connection.subscribe("HEARTBEAT", "STATUSTEXT") as inbox:
            texts: list[mavlink.MAVLink_message] = []
            vehicle_signs = False
            for _attempt in range(self.retries + 1):
                system, component = connection.target
                connection.mav.setup_signing_send(system, component, list(key), connection.signing.timestamp)
                deadline = time.monotonic() + self.wait_s
                while (left := deadline - time.monotonic()) > 0:
                    try:
                        msg = await inbox.get(left)
                    except GcsTimeoutError:
                        break
                    if msg.get_type() == "STATUSTEXT":
                        texts.append(msg)
                        if refusal := _refusal(texts):
                            raise SigningSetupError(f"the vehicle refused the key: {refusal}")
                        continue
                    signed = bool(msg.get_header().incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED)
                    vehicle_signs = signed
                    if (not signed) if removing else (signed and proof.signature_matches(msg.get_msgbuf())):
                        connection.signing.set_key(None if removing else key, proof.timestamp)
                        return
        if vehicle_signs and not connection.signing.keyed:
            why = "it has a key already: sign the request with --signing-key-file and that key"
        elif vehicle_signs:
            why = "its key is not the one of --signing-key-file"
        else:
            why = "no heartbeat of it showed the new key"
        raise SigningSetupError(f"the vehicle did not take the key: {why}")


def _refusal(texts: list[mavlink.MAVLink_message]) -> str | None:
    """The newest warning about signing among ``texts`` (chunks joined), if any."""
    refusals = [
        text for severity, text in joined_texts(texts)
        if text.startswith("signing:") and severity <= mavlink.MAV_SEVERITY_WARNING
    ]
    return refusals[-1] if refusals else None
