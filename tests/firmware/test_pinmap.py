"""The ports' pin headers agree with hw/pins.toml, and the pins can do their job."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PINMAP = tomllib.loads((ROOT / "hw" / "pins.toml").read_text())

# STM32F405 (LQFP64) pins that carry each function (datasheet table 9, with the AF).
STM32_FUNCTIONS = {
    "UART_TX": ({"PA9", "PB6"}, "UART"), "UART_RX": ({"PA10", "PB7"}, "UART"),
    "I2C_HAND_SCL": ({"PB6", "PB8"}, "I2C"), "I2C_HAND_SDA": ({"PB7", "PB9"}, "I2C"),
    "I2C_FOREARM_SCL": ({"PB10"}, "I2C"), "I2C_FOREARM_SDA": ({"PB11"}, "I2C"),
    "CAN_RX": ({"PA11", "PB8"}, "CAN"), "CAN_TX": ({"PA12", "PB9"}, "CAN"),
}
STM32_AF = {"UART": 7, "I2C": 4, "CAN": 9}
# ESP32: GPIO 6-11 are the module's flash; 34-39 are input only; 0, 2, 5, 12, 15 strap.
ESP32_FORBIDDEN = set(range(6, 12)) | {0, 2, 5, 12, 15}
ESP32_INPUT_ONLY = set(range(34, 40))


def header_text(board: str) -> str:
    return (ROOT / PINMAP[board]["header"]).read_text()


def stm32_header() -> tuple[dict[str, str], dict[str, int]]:
    text = header_text("stm32f405")
    pins = {m[1]: f"P{m[2]}{m[3]}" for m in re.finditer(
        r"^#define\s+EG_PIN_(\w+)\s+EG_PIN\('([A-K])',\s*(\d+)\)", text, re.M)}
    af = {m[1]: int(m[2]) for m in re.finditer(r"^#define\s+EG_AF_(\w+)\s+(\d+)", text, re.M)}
    return pins, af


def esp32_header() -> dict[str, int]:
    text = header_text("esp32")
    return {m[1]: int(m[2]) for m in re.finditer(r"^#define\s+EG_PIN_(\w+)\s+(\d+)", text, re.M)}


def test_stm32_header_matches_pinmap() -> None:
    pins, af = stm32_header()
    assert pins == PINMAP["stm32f405"]["pins"]
    assert af == PINMAP["stm32f405"]["af"]


def test_stm32_pins_carry_their_functions() -> None:
    pins, af = stm32_header()
    assert set(pins) == set(STM32_FUNCTIONS)
    for name, pin in pins.items():
        allowed, fn = STM32_FUNCTIONS[name]
        assert pin in allowed, f"{name} on {pin}: only {sorted(allowed)} carry it"
        assert af[fn] == STM32_AF[fn]
    assert len(set(pins.values())) == len(pins), "a pin used twice"


def test_esp32_header_matches_pinmap() -> None:
    assert esp32_header() == PINMAP["esp32"]["pins"]


def test_esp32_pins_are_usable() -> None:
    pins = esp32_header()
    assert len(set(pins.values())) == len(pins), "a pin used twice"
    for name, gpio in pins.items():
        assert gpio not in ESP32_FORBIDDEN, f"{name} on GPIO{gpio} (flash or strapping)"
        if name != "CAN_RX":  # SDA/SCL are open-drain outputs, CAN TX drives
            assert gpio not in ESP32_INPUT_ONLY, f"{name} on input-only GPIO{gpio}"


def test_every_pin_is_documented_in_the_hardware_readme() -> None:
    readme = (ROOT / "hw" / "README.md").read_text()
    for pin in PINMAP["stm32f405"]["pins"].values():
        assert pin in readme, pin
    for gpio in PINMAP["esp32"]["pins"].values():
        assert f"GPIO{gpio}" in readme, gpio
