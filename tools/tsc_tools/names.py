"""How DBC values read to people: choice names, decimals from the LSB, option names."""

from __future__ import annotations

import math
import re

from cantools.database.can import Signal

from . import proto


def signal(message: str, name: str) -> Signal:
    """Signal `name` of DBC message `message` (KeyError if either is unknown)."""
    return proto.message(message).get_signal_by_name(name)


def choice_name(message: str, sig_name: str, value: float) -> str:
    """The DBC value-table name of `value` (e.g. 'TRACKING'), else the number as text."""
    sig = signal(message, sig_name)
    if sig.choices and int(value) == value and int(value) in sig.choices:
        return str(sig.choices[int(value)])
    return format_value(sig, value)


def choice_value(sig: Signal, text: str) -> int | None:
    """The number of a value-table name (case-insensitive), or None."""
    for number, name in (sig.choices or {}).items():
        if str(name).upper() == text.upper():
            return number
    return None


def decimals(sig: Signal) -> int:
    """Decimal places of one LSB (0.001 -> 3, 1 -> 0)."""
    return max(0, round(-math.log10(sig.scale))) if sig.scale < 1 else 0


def format_value(sig: Signal, value: float) -> str:
    """A physical value with exactly the decimals its LSB carries."""
    places = decimals(sig)
    return f"{value:.{places}f}" if places else str(int(round(value)))


def option_name(sig_name: str) -> str:
    """'OmegaMax_rad_s' -> 'omega-max-rad-s': a command-line option from a signal name."""
    words = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", sig_name).split("_")
    return "-".join(w.lower() for w in words if w)


def command_name(msg_name: str) -> str:
    """'TSC_POSE_FIX' -> 'pose-fix'."""
    return msg_name.removeprefix("TSC_").lower().replace("_", "-")
