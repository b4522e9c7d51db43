"""MAVLink 2 signing of the ground-station links (shared/CONTRACT.md "Signing"): SETUP_SIGNING, the key on
disk and its timestamp kept, as PX4 and ArduPilot do.

The key comes from ``--signing-key-file`` (it wins), else from ``<state-dir>/signing.json``
(``{"secret_key": "<64 hex digits>" or null, "timestamp": N}``, mode 0600); no key: no signing, and
no file is written. The stored timestamp is restored as max(stored, now), saved once a minute while
keyed and at exit (:class:`~autopilot.services.statefile.DebouncedSave`, off the loop), so a restart
never reuses a timestamp. A file that cannot be read or makes no sense stops the start
(:class:`~flightkit.signing.SigningKeyError`): a vehicle whose key got lost must not quietly take
commands from anyone; delete the file to start without a key.

SETUP_SIGNING sets the key on every link at once (its ``initial_timestamp`` raises ours). Unsigned it is
taken only while no key is set: once keyed, the links drop it unless it is signed with the current key
(:mod:`flightkit.signing`). An all-zero key removes signing. While armed it is refused, as in PX4, so
a typo cannot lock the ground station out in flight. The outcome goes out as STATUSTEXT (signed with
the new key, if any); the key itself is never logged.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Callable
from pathlib import Path

from autopilot.services.links import LinkSet
from autopilot.services.statefile import DebouncedSave
from autopilot.services.statustext import StatusText
from flightkit.signing import SigningKeyError, is_no_key, parse_key
from flightkit.transport import MavlinkUdp, mavlink

log = logging.getLogger(__name__)

SIGNING_FILE = "signing.json"
TIMESTAMP_SAVE_PERIOD_S = 60.0
"""Wall seconds between saves of the timestamp while keyed (the contract: at least once a minute)."""
_FILE_MODE = 0o600
_HOW_TO_GO_ON = "fix it, or delete it to start without a key"


def load_signing_file(path: Path) -> tuple[bytes | None, int]:
    """(key or None, timestamp) stored in ``path``; (None, 0) if there is no file.

    Raises :class:`SigningKeyError` for a file that exists but cannot be used.
    """
    try:
        stored = json.loads(path.read_text())
    except (FileNotFoundError, NotADirectoryError):  # no file, or no state folder (it cannot be made)
        return None, 0
    except (OSError, ValueError) as exc:
        raise SigningKeyError(f"{path} unreadable ({exc}): {_HOW_TO_GO_ON}") from None
    key_text = stored.get("secret_key") if isinstance(stored, dict) else None
    timestamp = stored.get("timestamp", 0) if isinstance(stored, dict) else None
    if not isinstance(timestamp, int) or isinstance(timestamp, bool) or timestamp < 0:
        raise SigningKeyError(f"{path}: no valid timestamp: {_HOW_TO_GO_ON}")
    if key_text is None:
        return None, timestamp
    if not isinstance(key_text, str):
        raise SigningKeyError(f"{path}: secret_key is not a string: {_HOW_TO_GO_ON}")
    try:
        key = parse_key(key_text)
    except SigningKeyError as exc:
        raise SigningKeyError(f"{path}: {exc}: {_HOW_TO_GO_ON}") from None
    return (None if is_no_key(key) else key), timestamp


class SigningService:
    """SETUP_SIGNING on a :class:`LinkSet` and the persistence of its :attr:`LinkSet.signing`.

    ``armed()`` says whether the vehicle is armed (a key change is refused then).
    """

    def __init__(
        self,
        links: LinkSet,
        statustext: StatusText,
        state_dir: Path | None,
        command_line_key: bytes | None,
        armed: Callable[[], bool],
    ) -> None:
        self._links = links
        self._statustext = statustext
        self._armed = armed
        self._saver: DebouncedSave | None = None
        signing = links.signing
        if state_dir is not None:
            path = state_dir / SIGNING_FILE
            if command_line_key:
                signing.set_key(command_line_key, _stored_timestamp_or_zero(path))
            else:
                signing.set_key(*load_signing_file(path))
            self._saver = DebouncedSave(
                path, "signing key", self._snapshot, self._on_saved, delay_s=0.0, max_delay_s=0.0,
                mode=_FILE_MODE,
            )
            if command_line_key:
                self._saver.schedule()
        else:
            signing.set_key(command_line_key)
        if signing.keyed:
            log.info("signing: on (%s)", "--signing-key-file" if command_line_key else SIGNING_FILE)
        links.subscribe("SETUP_SIGNING", self._on_setup_signing)

    async def run(self) -> None:
        """Save the timestamp every :data:`TIMESTAMP_SAVE_PERIOD_S` while keyed (until cancelled)."""
        while True:
            await asyncio.sleep(TIMESTAMP_SAVE_PERIOD_S)
            if self._links.signing.keyed and self._saver is not None:
                self._saver.schedule()

    def close(self) -> None:
        """Save the key and timestamp now (at exit) and stop the saving thread."""
        if self._saver is None:
            return
        if self._links.signing.keyed:
            self._saver.schedule()
        self._saver.flush()
        self._saver.close()

    def _snapshot(self) -> dict[str, object]:
        signing = self._links.signing
        return {"secret_key": signing.key.hex() if signing.key else None, "timestamp": signing.timestamp}

    def _on_saved(self, error: str | None) -> None:
        if error is not None:
            self._statustext.refused(error, severity=mavlink.MAV_SEVERITY_ERROR)

    def _on_setup_signing(self, msg: mavlink.MAVLink_setup_signing_message, link: MavlinkUdp) -> None:
        signing = self._links.signing
        if signing.keyed and not msg.get_signed():  # the link drops these; the rule, stated where it applies
            return
        if self._armed():
            self._statustext.refused("signing: key not changed while armed", link)
            return
        key = bytes(msg.secret_key)
        who = f"system {msg.get_srcSystem()} on {link.address}"
        if is_no_key(key):
            if not signing.keyed:
                self._statustext.info("signing: no key to remove", link)
                return
            signing.set_key(None)
            log.info("signing: removed by %s", who)
            self._statustext.info("signing: off")
        else:
            changed = "changed" if signing.keyed else "set"
            signing.set_key(key, msg.initial_timestamp)
            log.info("signing: key %s by %s", changed, who)
            self._statustext.info(f"signing: key {changed}")
        if self._saver is not None:
            self._saver.schedule()


def _stored_timestamp_or_zero(path: Path) -> int:
    """The timestamp of a signing file that ``--signing-key-file`` overrides (0 if it has none)."""
    try:
        return load_signing_file(path)[1]
    except SigningKeyError:
        return 0
