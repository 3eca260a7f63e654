# The MCU firmware: one portable core (core/), one file per board (boards/).
#
#   make            the host build (build/host/ultraswarm-mcu) and the core's C tests
#   make check      run the core's C tests
#   make arm        the LPC2148 build (build/lpc2148/ultraswarm-mcu.elf, .bin), with arm-none-eabi-gcc
#
# The MAVLink headers are generated from the dialect (../dialect/ultraswarm.xml) into
# build/mavlink on every change of the XML or the generator, never kept as a copy.
PYTHON   ?= ../.venv/bin/python
CC       ?= gcc
ARM_CC   ?= arm-none-eabi-gcc
ARM_OBJCOPY ?= arm-none-eabi-objcopy
BUILD    ?= build
MAVLINK  := $(BUILD)/mavlink
WARN     := -Wall -Wextra -Werror -Wno-address-of-packed-member
CFLAGS_COMMON := -std=c11 $(WARN) -Icore -I$(MAVLINK)
CORE     := core/mcu.c core/hal_codec.c core/actuators.c core/sensors.c
HEADERS  := $(wildcard core/*.h) $(MAVLINK)/ultraswarm/mavlink.h

.PHONY: all check arm clean headers

all: $(BUILD)/host/ultraswarm-mcu $(BUILD)/host/test_core

headers: $(MAVLINK)/ultraswarm/mavlink.h

$(MAVLINK)/ultraswarm/mavlink.h: ../dialect/ultraswarm.xml ../dialect/generate.py
	rm -rf $(MAVLINK)
	cd .. && $(abspath $(PYTHON)) -m dialect.generate --c $(abspath $(MAVLINK)) > /dev/null
	touch $@

$(BUILD)/host/ultraswarm-mcu: $(CORE) boards/host/board_host.c boards/host/board_link.h $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_COMMON) -O2 $(CORE) boards/host/board_host.c -o $@

$(BUILD)/host/test_core: $(CORE) tests/test_core.c $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_COMMON) -O1 -g $(CORE) tests/test_core.c -lm -o $@

check: $(BUILD)/host/test_core
	$(BUILD)/host/test_core

ARM_FLAGS := -mcpu=arm7tdmi -marm -Os -ffunction-sections -fdata-sections
arm: $(BUILD)/lpc2148/ultraswarm-mcu.bin

$(BUILD)/lpc2148/ultraswarm-mcu.elf: $(CORE) boards/lpc2148/board_lpc2148.c boards/lpc2148/startup.S boards/lpc2148/lpc2148.ld $(HEADERS)
	@mkdir -p $(dir $@)
	$(ARM_CC) $(CFLAGS_COMMON) $(ARM_FLAGS) $(CORE) boards/lpc2148/board_lpc2148.c \
		boards/lpc2148/startup.S -T boards/lpc2148/lpc2148.ld -nostartfiles \
		--specs=nano.specs --specs=nosys.specs -Wl,--gc-sections -o $@

$(BUILD)/lpc2148/ultraswarm-mcu.bin: $(BUILD)/lpc2148/ultraswarm-mcu.elf
	$(ARM_OBJCOPY) -O binary $< $@

clean:
	rm -rf $(BUILD)
