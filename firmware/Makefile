# smarod firmware: `make` builds build/smarod.elf (+ .hex) with avr-gcc for the ATmega328P,
# `make size` prints flash/RAM use, `make host-test` runs the host unit tests (g++),
# `make harness` builds the simavr harness, `make upload PORT=/dev/ttyACM0` uploads with avrdude
# (`flash` is the same; `FAN=1` uploads build/smarod-fan.hex, for a robot with a fan on A1).
MCU      ?= atmega328p
F_CPU    ?= 16000000UL
BUILD    ?= build
SRC_DIR  := smarod/src
CORE_SRC := $(SRC_DIR)/crc16.cpp $(SRC_DIR)/cobs.cpp $(SRC_DIR)/frame.cpp \
            $(SRC_DIR)/messages.cpp $(SRC_DIR)/safety.cpp $(SRC_DIR)/calibration.cpp \
            $(SRC_DIR)/app.cpp
AVR_SRC  := $(CORE_SRC) $(SRC_DIR)/board_avr.cpp main.cpp
HEADERS  := $(wildcard $(SRC_DIR)/*.h)

AVR_CXX     ?= avr-g++
AVR_OBJCOPY ?= avr-objcopy
AVR_SIZE    ?= avr-size
AVR_CXXFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu++11 -Wall -Wextra -Werror \
                -fno-exceptions -fno-rtti -ffunction-sections -fdata-sections -flto
AVR_LDFLAGS  := -mmcu=$(MCU) -Wl,--gc-sections -flto -Os

HOST_CXX      ?= g++
HOST_CXXFLAGS := -std=c++11 -O1 -g -Wall -Wextra -Werror -I$(SRC_DIR) -Ihost-tests
HOST_SRC      := $(CORE_SRC) host-tests/board_fake.cpp host-tests/json.cpp host-tests/test_main.cpp

CC             ?= cc
HARNESS_CFLAGS := -O2 -Wall -Wextra -std=gnu11 $(shell pkg-config --cflags simavr 2>/dev/null)
HARNESS_LIBS   := $(shell pkg-config --libs simavr 2>/dev/null) -lelf -lutil -lm

.PHONY: all size host-test harness flash upload clean

all: $(BUILD)/smarod.elf $(BUILD)/smarod.hex $(BUILD)/smarod-fan.elf $(BUILD)/smarod-fan.hex

$(BUILD)/smarod.elf: $(AVR_SRC) $(HEADERS) Makefile
	@mkdir -p $(BUILD)
	$(AVR_CXX) $(AVR_CXXFLAGS) $(AVR_LDFLAGS) -o $@ $(AVR_SRC)

# The same firmware for a robot with a fan on A1 (`make upload FAN=1` uploads it).
$(BUILD)/smarod-fan.elf: $(AVR_SRC) $(HEADERS) Makefile
	@mkdir -p $(BUILD)
	$(AVR_CXX) $(AVR_CXXFLAGS) -DSMAROD_FAN_FITTED=1 $(AVR_LDFLAGS) -o $@ $(AVR_SRC)

$(BUILD)/%.hex: $(BUILD)/%.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

# Fails when the image does not fit an Uno: 32 256 B of flash (32 KB less the 512 B
# bootloader) and 2 048 B of RAM for .data + .bss + .noinit (the stack needs the rest).
FLASH_LIMIT ?= 32256
RAM_LIMIT   ?= 2048
size: $(BUILD)/smarod.elf
	$(AVR_SIZE) --format=avr --mcu=$(MCU) $< 2>/dev/null || $(AVR_SIZE) $<
	@set -- $$($(AVR_SIZE) -A $< | awk '/^\.text|^\.data/ {f+=$$2} /^\.data|^\.bss|^\.noinit/ {r+=$$2} END {print f+0, r+0}'); \
	  echo "flash $$1 B (limit $(FLASH_LIMIT)), RAM $$2 B (limit $(RAM_LIMIT))"; \
	  test $$1 -le $(FLASH_LIMIT) || { echo "flash over the Uno's $(FLASH_LIMIT) B"; exit 1; }; \
	  test $$2 -le $(RAM_LIMIT) || { echo "RAM over the Uno's $(RAM_LIMIT) B"; exit 1; }

$(BUILD)/host-tests: $(HOST_SRC) $(HEADERS) host-tests/*.h Makefile
	@mkdir -p $(BUILD)
	$(HOST_CXX) $(HOST_CXXFLAGS) -o $@ $(HOST_SRC)

host-test: $(BUILD)/host-tests
	$(BUILD)/host-tests ../docs/protocol-vectors.json

$(BUILD)/smarod-harness: harness/smarod_harness.c Makefile
	@mkdir -p $(BUILD)
	$(CC) $(HARNESS_CFLAGS) -o $@ $< $(HARNESS_LIBS)

harness: $(BUILD)/smarod-harness

# Uploads through the Uno's bootloader (optiboot, 115 200 baud) with Debian's avrdude:
# make -C firmware upload PORT=/dev/ttyACM0
PORT ?= /dev/ttyACM0
FAN  ?= 0
UPLOAD_HEX := $(if $(filter 1,$(FAN)),$(BUILD)/smarod-fan.hex,$(BUILD)/smarod.hex)
upload: $(UPLOAD_HEX)
	@command -v avrdude >/dev/null || { echo "avrdude is missing: scripts/install-firmware-deps (or apt-get install avrdude)"; exit 1; }
	@test -e $(PORT) || { echo "no $(PORT): plug the Uno in (smarod ports lists the ports) or give PORT=..."; exit 1; }
	avrdude -p $(MCU) -c arduino -P $(PORT) -b 115200 -D -U flash:w:$<:i

flash: upload

clean:
	rm -rf $(BUILD)

# Compiles the sketch the way the Arduino IDE does (Arduino AVR core from Debian's
# arduino-core-avr; the .ino gets `#include <Arduino.h>` prepended): proves the sketch builds
# with the core's main(), Timer0 and micros().
ARDUINO_CORE ?= /usr/share/arduino/hardware/arduino/avr
ARDUINO_FLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
                 -Os -ffunction-sections -fdata-sections -flto \
                 -I$(ARDUINO_CORE)/cores/arduino -I$(ARDUINO_CORE)/variants/standard
.PHONY: arduino-sketch
arduino-sketch:
	@test -d $(ARDUINO_CORE)/cores/arduino || { echo "no Arduino AVR core at $(ARDUINO_CORE) (apt-get install arduino-core-avr)"; exit 1; }
	@rm -rf $(BUILD)/sketch && mkdir -p $(BUILD)/sketch
	@printf '#include <Arduino.h>\n#line 1 "smarod.ino"\n' > $(BUILD)/sketch/smarod.ino.cpp
	@cat smarod/smarod.ino >> $(BUILD)/sketch/smarod.ino.cpp
	@cd $(BUILD)/sketch && for f in $(ARDUINO_CORE)/cores/arduino/*.c; do avr-gcc $(ARDUINO_FLAGS) -std=gnu11 -c $$f -o core_$$(basename $$f).o 2>/dev/null || echo "  (core file $$(basename $$f) skipped)"; done
	@# Core files this avr-gcc cannot build (WString needs a newer libc) are left out: the
	@# sketch does not use them, and the link below fails if anything needed is missing.
	@cd $(BUILD)/sketch && for f in $(ARDUINO_CORE)/cores/arduino/*.cpp; do avr-g++ $(ARDUINO_FLAGS) -std=gnu++11 -fno-exceptions -c $$f -o core_$$(basename $$f).o 2>/dev/null || echo "  (core file $$(basename $$f) skipped)"; done
	@cd $(BUILD)/sketch && avr-gcc-ar rcs core.a core_*.o
	avr-g++ $(ARDUINO_FLAGS) -std=gnu++11 -fno-exceptions -fno-rtti -Wall -Wextra -I$(CURDIR)/smarod \
	  -Wl,--gc-sections -o $(BUILD)/sketch/smarod.elf $(BUILD)/sketch/smarod.ino.cpp \
	  $(addprefix $(CURDIR)/,$(CORE_SRC) $(SRC_DIR)/board_avr.cpp) $(BUILD)/sketch/core.a
	$(AVR_SIZE) $(BUILD)/sketch/smarod.elf
