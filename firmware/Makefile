# smarod firmware: `make` builds build/smarod.elf (+ .hex) with avr-gcc for the ATmega328P,
# `make size` prints flash/RAM use, `make host-test` runs the host unit tests (g++),
# `make harness` builds the simavr harness, `make flash PORT=/dev/ttyACM0` uploads with avrdude.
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

.PHONY: all size host-test harness flash clean

all: $(BUILD)/smarod.elf $(BUILD)/smarod.hex

$(BUILD)/smarod.elf: $(AVR_SRC) $(HEADERS) Makefile
	@mkdir -p $(BUILD)
	$(AVR_CXX) $(AVR_CXXFLAGS) $(AVR_LDFLAGS) -o $@ $(AVR_SRC)

$(BUILD)/smarod.hex: $(BUILD)/smarod.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

size: $(BUILD)/smarod.elf
	$(AVR_SIZE) --format=avr --mcu=$(MCU) $< 2>/dev/null || $(AVR_SIZE) $<

$(BUILD)/host-tests: $(HOST_SRC) $(HEADERS) host-tests/*.h Makefile
	@mkdir -p $(BUILD)
	$(HOST_CXX) $(HOST_CXXFLAGS) -o $@ $(HOST_SRC)

host-test: $(BUILD)/host-tests
	$(BUILD)/host-tests ../docs/protocol-vectors.json

$(BUILD)/smarod-harness: harness/smarod_harness.c Makefile
	@mkdir -p $(BUILD)
	$(CC) $(HARNESS_CFLAGS) -o $@ $< $(HARNESS_LIBS)

harness: $(BUILD)/smarod-harness

flash: $(BUILD)/smarod.hex
	avrdude -p $(MCU) -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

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
