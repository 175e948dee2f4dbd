"""MAVLink 2 signing keys: read from a key file, checked like any other input.

A key file holds either the 32-byte secret as 64 hexadecimal digits, or a passphrase whose
SHA-256 is the secret (what MAVProxy's ``signing setup PASSPHRASE`` uses, so the same file
works with it). Keep key files private: whoever holds the secret can command the vehicle.
"""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

from common.errors import InputError

KEY_BYTES = 32
MAX_KEY_FILE_BYTES = 4096
_HEX_KEY = re.compile(rf"^[0-9a-fA-F]{{{2 * KEY_BYTES}}}$")


def load_signing_key(path: str | Path, field: str = "signing key") -> bytes:
    """The 32-byte secret in ``path`` (raises :class:`InputError` naming the file and field)."""
    path = Path(path)
    try:
        data = path.read_bytes()[:MAX_KEY_FILE_BYTES + 1]
    except FileNotFoundError:
        raise InputError("no such key file", file=path, field=field) from None
    except OSError as error:
        raise InputError(f"cannot read the key file: {error.strerror}", file=path, field=field) from None
    if len(data) > MAX_KEY_FILE_BYTES:
        raise InputError(f"a key file holds at most {MAX_KEY_FILE_BYTES} bytes", file=path, field=field)
    try:
        text = data.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise InputError("a key file holds 64 hex digits or a passphrase (UTF-8 text)", file=path, field=field) from None
    if not text:
        raise InputError("the key file is empty", file=path, field=field)
    if _HEX_KEY.match(text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()
