"""Serial port discovery (pyserial's list_ports), marking the ports likely to be a glove.

Heuristic, in order:
1. A USB port whose vendor:product is a bridge the glove boards use is *likely*:
   Espressif native USB (303a:*), Silicon Labs CP210x (10c4:ea60), WCH CH340 (1a86:7523),
   FTDI (0403:*), STM32 virtual COM port (0483:5740).
2. Otherwise a USB CDC-ACM device (Linux ``/dev/ttyACM*``, or "CDC"/"ACM" in its
   description or interface) is *likely* too: that is how most boards' native USB shows up.
3. Anything else (on-board UARTs ``/dev/ttyS*``, Bluetooth, unknown USB) is listed but not
   marked. The mark is only a hint: the answer to IDENTIFY is the proof.
"""

from __future__ import annotations

from dataclasses import dataclass

from serial.tools import list_ports

#: (vid, pid or None for any product) -> what it is
KNOWN_BRIDGES: dict[tuple[int, int | None], str] = {
    (0x303A, None): "Espressif native USB",
    (0x10C4, 0xEA60): "Silicon Labs CP210x",
    (0x1A86, 0x7523): "WCH CH340",
    (0x0403, None): "FTDI",
    (0x0483, 0x5740): "STM32 virtual COM port",
}


@dataclass(frozen=True, slots=True)
class PortInfo:
    device: str
    description: str
    vid: int | None
    pid: int | None
    manufacturer: str | None
    serial_number: str | None
    likely_glove: bool
    reason: str

    @property
    def usb_id(self) -> str:
        return "" if self.vid is None else f"{self.vid:04x}:{(self.pid or 0):04x}"


def classify(device: str, vid: int | None, pid: int | None, description: str = "",
             interface: str | None = None) -> tuple[bool, str]:
    """(likely a glove, why) for one port, by the heuristic of this module's docstring."""
    if vid is not None:
        for (kv, kp), name in KNOWN_BRIDGES.items():
            if vid == kv and (kp is None or pid == kp):
                return True, name
    text = f"{description} {interface or ''}".upper()
    if "TTYACM" in device.upper() or "CDC" in text or " ACM" in f" {text}":
        return True, "USB CDC-ACM"
    if vid is not None:
        return False, "unknown USB device"
    return False, "not USB"


def list_serial_ports(include_all: bool = True) -> list[PortInfo]:
    """All serial ports (or only likely gloves), likely gloves first."""
    out = []
    for p in list_ports.comports():
        likely, why = classify(p.device, p.vid, p.pid, p.description or "", p.interface)
        if not include_all and not likely:
            continue
        out.append(PortInfo(p.device, p.description or "", p.vid, p.pid, p.manufacturer,
                            p.serial_number, likely, why))
    out.sort(key=lambda i: (not i.likely_glove, i.device))
    return out
