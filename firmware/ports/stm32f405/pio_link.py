"""PlatformIO extra script for the bare-metal stm32f405 env: link like stm32.mk does
(hard-float ABI, no vendor startup files, newlib-nano, dead code removed)."""

Import("env")  # type: ignore[name-defined]  # noqa: F821  (SCons builtin)

env.Append(  # type: ignore[name-defined]  # noqa: F821
    LINKFLAGS=["-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-nostartfiles",
               "--specs=nano.specs", "-Wl,--gc-sections"],
    LIBS=["c", "gcc"],
)
