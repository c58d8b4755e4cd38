# Build the MAMR HIL sketch for the Arduino Uno (ATmega328P, 16 MHz) with Debian's packages only:
# gcc-avr, avr-libc and arduino-core-avr (the Arduino AVR core in /usr/share/arduino).  The Arduino
# core is compiled here with the flags of its platform.txt, so no IDE, arduino-cli or Arduino.mk
# (whose version detection needs the full IDE tree) is involved.
#
#   make -C firmware          build/mamr_hil.elf and .hex, print flash and RAM use, check the RAM budget
#   make -C firmware pil      build/mamr_pil, the processor-in-the-loop harness on libsimavr (host gcc)
#   make -C firmware clean
#
# Flash the real board: avrdude -p atmega328p -c arduino -P /dev/ttyACM0 -b 115200 \
#                         -U flash:w:firmware/build/mamr_hil.hex:i

ARDUINO_DIR ?= /usr/share/arduino/hardware/arduino/avr
CORE := $(ARDUINO_DIR)/cores/arduino
VARIANT := $(ARDUINO_DIR)/variants/standard
MCU := atmega328p
F_CPU := 16000000L
# RAM of the ATmega328P [bytes], and the most .data + .bss may take: 75 %, so at least 25 % is left for
# the stack (docs/firmware.md)
RAM_BYTES := 2048
RAM_LIMIT := 1536
FLASH_LIMIT := 32256

BUILD := build
SKETCH := mamr_hil
SRC := $(SKETCH)

CC := avr-gcc
CXX := avr-g++
OBJCOPY := avr-objcopy
SIZE := avr-size

DEFS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR
INCS := -I$(CORE) -I$(VARIANT) -I$(SRC)
CFLAGS := -c -g -Os -std=gnu11 -ffunction-sections -fdata-sections -MMD -flto -fno-fat-lto-objects $(DEFS) $(INCS)
CXXFLAGS := -c -g -Os -std=gnu++11 -fpermissive -fno-exceptions -ffunction-sections -fdata-sections \
	-fno-threadsafe-statics -Wno-error=narrowing -MMD -flto $(DEFS) $(INCS)
ASFLAGS := -c -g -x assembler-with-cpp -flto -MMD $(DEFS) $(INCS)
# the Arduino core builds with the IDE's default warning level (none); this project's code with all warnings
CORE_WARN := -w
APP_WARN := -Wall -Wextra
LDFLAGS := -Os -g -flto -fuse-linker-plugin -Wl,--gc-sections -mmcu=$(MCU)

CORE_C := $(wildcard $(CORE)/*.c)
CORE_CXX := $(wildcard $(CORE)/*.cpp)
CORE_S := $(wildcard $(CORE)/*.S)
CORE_OBJ := $(patsubst $(CORE)/%,$(BUILD)/core/%.o,$(CORE_C) $(CORE_CXX) $(CORE_S))
APP_OBJ := $(BUILD)/$(SKETCH).ino.cpp.o $(BUILD)/mamr_protocol.c.o $(BUILD)/mamr_device.c.o

.PHONY: all size clean pil
all: $(BUILD)/$(SKETCH).hex size

$(BUILD)/core/%.c.o: $(CORE)/%.c | $(BUILD)/core
	$(CC) $(CFLAGS) $(CORE_WARN) $< -o $@
$(BUILD)/core/%.cpp.o: $(CORE)/%.cpp | $(BUILD)/core
	$(CXX) $(CXXFLAGS) $(CORE_WARN) $< -o $@
$(BUILD)/core/%.S.o: $(CORE)/%.S | $(BUILD)/core
	$(CC) $(ASFLAGS) $< -o $@
# Debian's avr-gcc 5.4 defines DECIMAL_DIG in <float.h> for C99 only, not C++11; the core's WString.cpp
# needs it (later gcc define it for C++11 too): give it the compiler's own value
$(BUILD)/core/WString.cpp.o: CXXFLAGS += -DDECIMAL_DIG=__DECIMAL_DIG__
$(BUILD)/core.a: $(CORE_OBJ)
	rm -f $@ && avr-gcc-ar rcs $@ $^

# the sketch as the Arduino builder sees it: Arduino.h first, then the .ino as C++
$(BUILD)/$(SKETCH).ino.cpp: $(SRC)/$(SKETCH).ino | $(BUILD)
	{ echo '#include <Arduino.h>'; echo '#line 1 "$(SKETCH).ino"'; cat $<; } > $@
$(BUILD)/$(SKETCH).ino.cpp.o: $(BUILD)/$(SKETCH).ino.cpp
	$(CXX) $(CXXFLAGS) $(APP_WARN) $< -o $@
$(BUILD)/%.c.o: $(SRC)/%.c | $(BUILD)
	$(CC) $(CFLAGS) $(APP_WARN) -Werror $< -o $@

$(BUILD)/$(SKETCH).elf: $(APP_OBJ) $(BUILD)/core.a
	$(CC) $(LDFLAGS) -o $@ $(APP_OBJ) $(BUILD)/core.a -lm
$(BUILD)/$(SKETCH).hex: $(BUILD)/$(SKETCH).elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

# flash = .text + .data, RAM = .data + .bss (statics; the rest of the 2 KB is the stack)
size: $(BUILD)/$(SKETCH).elf
	@$(SIZE) -A $< | awk -v ram_limit=$(RAM_LIMIT) -v ram=$(RAM_BYTES) -v flash_limit=$(FLASH_LIMIT) ' \
	  $$1 == ".text" { t = $$2 } $$1 == ".data" { d = $$2 } $$1 == ".bss" { b = $$2 } \
	  END { f = t + d; r = d + b; \
	    printf "flash: %d bytes of %d (%.1f %%)\n", f, flash_limit, 100 * f / flash_limit; \
	    printf "RAM:   %d bytes of %d (%.1f %%; %d bytes, %.1f %% free for the stack)\n", r, ram, 100 * r / ram, ram - r, 100 * (ram - r) / ram; \
	    if (f > flash_limit) { print "flash use over the Uno'"'"'s " flash_limit " bytes" > "/dev/stderr"; exit 1 } \
	    if (r > ram_limit) { print "RAM use over " ram_limit " bytes: less than 25 % of the 2 KB left for the stack" > "/dev/stderr"; exit 1 } }'

$(BUILD) $(BUILD)/core:
	mkdir -p $@

# processor-in-the-loop harness (host program on libsimavr, Debian's libsimavr-dev)
# (no pkg-config: Debian's simavr.pc requires libelf.pc, which only libelf-dev ships, and the shared
# libsimavr needs no libelf headers)
PIL_CFLAGS := -O2 -std=gnu99 -Wall -Wextra -Werror -I/usr/include/simavr
PIL_LIBS := -lsimavr -lsimavrparts -lutil -lpthread
pil: $(BUILD)/mamr_pil
$(BUILD)/mamr_pil: pil/mamr_pil.c | $(BUILD)
	gcc $(PIL_CFLAGS) $< -o $@ $(PIL_LIBS)

clean:
	rm -rf $(BUILD)

-include $(wildcard $(BUILD)/*.d $(BUILD)/core/*.d)
