# stm32.mk -- the STM32F405 images, included by the top-level Makefile.
#   make firmware-stm32   build/stm32f405/ergoglove.{elf,bin}       the board image
#                         build/stm32f405-qemu/ergoglove.{elf,bin}  the QEMU variant
# Needs Debian's gcc-arm-none-eabi and libnewlib-arm-none-eabi.
# Board options: STM32_HSE_HZ (crystal, default 8000000), STM32_CAN_NODE (1..127, 0 = no
# CAN; default 1), STM32_BAUD (default 921600), STM32_PLACEMENT (BNO055 P0..P7, default 1).
# A change of options needs `make clean-stm32` first (objects are not keyed on them).

STM32_DIR := firmware/ports/stm32f405
STM32_BUILD := $(BUILD)/stm32f405
STM32_QEMU_BUILD := $(BUILD)/stm32f405-qemu
ARM_PREFIX ?= arm-none-eabi-
ARM_CC := $(ARM_PREFIX)gcc
ARM_OBJCOPY := $(ARM_PREFIX)objcopy
ARM_SIZE := $(ARM_PREFIX)size
STM32_HSE_HZ ?= 8000000
STM32_CAN_NODE ?= 1
STM32_BAUD ?= 921600
STM32_PLACEMENT ?= 1

STM32_ARCH := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
STM32_CFLAGS := $(STM32_ARCH) -std=c11 -Os -g -ffunction-sections -fdata-sections \
    -fno-common -Wall -Wextra -Werror -MMD -MP \
    -I$(STM32_DIR) -Ifirmware/core -Ifirmware/sim \
    -DEG_STM32_BAUD=$(STM32_BAUD)u -DEG_STM32_PLACEMENT=$(STM32_PLACEMENT)u
STM32_LDFLAGS := $(STM32_ARCH) -nostartfiles --specs=nano.specs -Wl,--gc-sections \
    -T$(STM32_DIR)/stm32f405.ld
# libc for memcpy/memset (and libm for the QEMU variant's simulated sensors); no syscall
# stubs are linked, so anything that needed a heap (_sbrk) would fail to link.
STM32_LIBS := -lc -lgcc

STM32_CORE_SRC := $(wildcard firmware/core/*.c)
STM32_BOARD_SRC := $(addprefix $(STM32_DIR)/,startup.c sys.c usart.c i2c.c i2c_timing.c \
    can.c can_util.c flash_log.c flash_stm32.c board_hw.c main.c) $(STM32_CORE_SRC)
STM32_QEMU_SRC := $(addprefix $(STM32_DIR)/,startup.c sys.c usart.c flash_log.c board_qemu.c main.c) \
    firmware/sim/egsim_bno055.c firmware/sim/egsim_motion.c $(STM32_CORE_SRC)

STM32_BOARD_OBJ := $(patsubst %.c,$(STM32_BUILD)/obj/%.o,$(STM32_BOARD_SRC))
STM32_QEMU_OBJ := $(patsubst %.c,$(STM32_QEMU_BUILD)/obj/%.o,$(STM32_QEMU_SRC))

.PHONY: firmware-stm32 clean-stm32
firmware-stm32: $(STM32_BUILD)/ergoglove.bin $(STM32_QEMU_BUILD)/ergoglove.bin
	@$(ARM_SIZE) $(STM32_BUILD)/ergoglove.elf $(STM32_QEMU_BUILD)/ergoglove.elf

clean-stm32:
	rm -rf $(STM32_BUILD) $(STM32_QEMU_BUILD)

$(STM32_BUILD)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	@echo "  CC [stm32]      $<"
	@$(ARM_CC) $(STM32_CFLAGS) -DEG_STM32_HSE_HZ=$(STM32_HSE_HZ)u \
	    -DEG_STM32_CAN_NODE=$(STM32_CAN_NODE)u -c $< -o $@

$(STM32_QEMU_BUILD)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	@echo "  CC [stm32-qemu] $<"
	@$(ARM_CC) $(STM32_CFLAGS) -DEG_STM32_QEMU -DEGSIM_NO_FILE_MOTION -c $< -o $@

$(STM32_BUILD)/ergoglove.elf: $(STM32_BOARD_OBJ) $(STM32_DIR)/stm32f405.ld
	@echo "  LD   $@"
	@$(ARM_CC) $(STM32_LDFLAGS) -Wl,-Map=$(STM32_BUILD)/ergoglove.map $(STM32_BOARD_OBJ) \
	    $(STM32_LIBS) -o $@

$(STM32_QEMU_BUILD)/ergoglove.elf: $(STM32_QEMU_OBJ) $(STM32_DIR)/stm32f405.ld
	@echo "  LD   $@"
	@$(ARM_CC) $(STM32_LDFLAGS) -Wl,-Map=$(STM32_QEMU_BUILD)/ergoglove.map $(STM32_QEMU_OBJ) \
	    -lm $(STM32_LIBS) -o $@

%/ergoglove.bin: %/ergoglove.elf
	@$(ARM_OBJCOPY) -O binary $< $@

-include $(STM32_BOARD_OBJ:.o=.d) $(STM32_QEMU_OBJ:.o=.d)
