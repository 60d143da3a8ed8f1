# Real AVR build of one Romeo BLE image with avr-gcc and Debian's
# arduino-core-avr (packages gcc-avr, avr-libc, arduino-core-avr).
#
#   make -f avr.mk IMAGE=romeo_ble
#   make -f avr.mk IMAGE=romeo_ble_test IMAGE_DEFS=-DRTOD_TEST_BUILD=1
#   (BUILD_ROOT=dir puts the images in dir/$(IMAGE)/ instead of build/)
#
# Output: build/$(IMAGE)/$(IMAGE).elf and .hex (+ a size check that fails
# when flash > 32256 B or static RAM > 1536 B) and $(IMAGE).manifest.json
# (the firmware id, firmware/build_id.py). Normally driven by Makefile.

# No implicit rules: the dependency files name core headers such as `new`,
# which a built-in rule would otherwise try to "make" from new.cpp.
MAKEFLAGS  += --no-builtin-rules
.SUFFIXES:

IMAGE      ?= romeo_ble
IMAGE_DEFS ?=
SKETCH     ?= romeo_ble
# a sibling sketch folder whose units this sketch uses (romeo_multi: romeo_ble):
# on the include path, its .cpp compiled in, its files in the firmware id
SHARED     ?=

FW_DIR     := $(patsubst %/,%,$(dir $(abspath $(lastword $(MAKEFILE_LIST)))))
BUILD_ROOT ?= $(FW_DIR)/build
BUILD      := $(BUILD_ROOT)/$(IMAGE)
SKETCH_DIR := $(FW_DIR)/$(SKETCH)
LIB_DIR    := $(FW_DIR)/rtod_link/src
SHARED_DIR := $(if $(SHARED),$(FW_DIR)/$(SHARED))
SHARED_INC := $(if $(SHARED),-I$(SHARED_DIR))
SHARED_ID  := $(if $(SHARED),--library $(SHARED_DIR))

ARDUINO_AVR ?= /usr/share/arduino/hardware/arduino/avr
CORE_DIR    := $(ARDUINO_AVR)/cores/arduino
VARIANT_DIR := $(ARDUINO_AVR)/variants/standard

# The compiler cache when ccache is installed (RTOD_CCACHE=0: off), in the
# tree's build/ccache as the native builds' (tools/compiler_cache.cmake;
# CCACHE_DIR to put it elsewhere): the same sources built into another
# BUILD_ROOT (the AVR build test's fresh tree, the docs' out/firmware-build,
# the simavr tier's firmware/build) are hits, warnings replayed. The link
# (LTO's code generation) always runs.
CCACHE_BIN := $(if $(filter 0,$(RTOD_CCACHE)),,$(shell command -v ccache 2>/dev/null))
ifneq ($(CCACHE_BIN),)
CCACHE_DIR ?= $(abspath $(FW_DIR)/../build/ccache)
CCACHE_MAXSIZE ?= 1G
export CCACHE_DIR CCACHE_MAXSIZE
endif
CC      := $(CCACHE_BIN) avr-gcc
CXX     := $(CCACHE_BIN) avr-g++
OBJCOPY := avr-objcopy
SIZE    := avr-size
PYTHON  ?= python3

FLASH_MAX ?= 32256
RAM_MAX   ?= 1536

# LTO works with Debian's avr-gcc 5.4; `make LTO=` turns it off.
LTO ?= -flto

MCU_FLAGS := -mmcu=atmega328p -DF_CPU=16000000L -DARDUINO=10819 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
             -DDECIMAL_DIG=__DECIMAL_DIG__
COMMON    := $(MCU_FLAGS) -Os -g -ffunction-sections -fdata-sections $(LTO) -MMD -MP \
             -I$(CORE_DIR) -I$(VARIANT_DIR) -I$(LIB_DIR) -I$(SKETCH_DIR) $(SHARED_INC) -I$(BUILD)/gen $(IMAGE_DEFS)
CFLAGS    := $(COMMON) -std=gnu11 -fno-fat-lto-objects
CXXFLAGS  := $(COMMON) -std=gnu++11 -fpermissive -fno-exceptions -fno-threadsafe-statics -Wno-error=narrowing
ASFLAGS   := $(COMMON) -x assembler-with-cpp
OWN_WARN  := -Wall -Wextra
LDFLAGS   := -mmcu=atmega328p -Os $(LTO) -fuse-linker-plugin -Wl,--gc-sections

CORE_C   := $(wildcard $(CORE_DIR)/*.c)
CORE_CPP := $(wildcard $(CORE_DIR)/*.cpp)
CORE_S   := $(wildcard $(CORE_DIR)/*.S)
CORE_OBJ := $(patsubst $(CORE_DIR)/%,$(BUILD)/core/%.o,$(CORE_C) $(CORE_CPP) $(CORE_S))

SKETCH_INO := $(SKETCH_DIR)/$(SKETCH).ino
SKETCH_CPP := $(wildcard $(SKETCH_DIR)/*.cpp)
LIB_CPP    := $(wildcard $(LIB_DIR)/*.cpp)
SHARED_CPP := $(if $(SHARED),$(wildcard $(SHARED_DIR)/*.cpp))
OWN_OBJ    := $(BUILD)/sketch/$(SKETCH).ino.o \
              $(patsubst $(SKETCH_DIR)/%,$(BUILD)/sketch/%.o,$(SKETCH_CPP)) \
              $(patsubst $(LIB_DIR)/%,$(BUILD)/lib/%.o,$(LIB_CPP)) \
              $(patsubst $(SHARED_DIR)/%,$(BUILD)/shared/%.o,$(SHARED_CPP))

ELF := $(BUILD)/$(IMAGE).elf
HEX := $(BUILD)/$(IMAGE).hex
GEN := $(BUILD)/gen
ID_HEADER := $(GEN)/rtod_build_id.h
MANIFEST  := $(BUILD)/$(IMAGE).manifest.json

.PHONY: all size FORCE
all: $(HEX) size $(MANIFEST)

# The firmware id (firmware/build_id.py) of the sources as they are now:
# the script runs on every make and rewrites the header only when the id
# changed, so the objects that include it rebuild exactly then. The manifest
# beside the ELF is written once the ELF is linked (rtod flash and the
# simavr tier compare it with the tree).
$(ID_HEADER): FORCE
	@$(PYTHON) $(FW_DIR)/build_id.py --tree $(FW_DIR)/.. --image $(IMAGE) --sketch firmware/$(SKETCH) --avr \
	  $(SHARED_ID) $(patsubst -D%,--define %,$(IMAGE_DEFS)) --header $@

$(MANIFEST): $(ELF)
	@$(PYTHON) $(FW_DIR)/build_id.py --tree $(FW_DIR)/.. --image $(IMAGE) --sketch firmware/$(SKETCH) --avr \
	  $(SHARED_ID) $(patsubst -D%,--define %,$(IMAGE_DEFS)) --manifest $@

size: $(ELF)
	$(PYTHON) $(FW_DIR)/check_size.py --name $(IMAGE) --flash-max $(FLASH_MAX) --ram-max $(RAM_MAX) $(ELF)

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

$(ELF): $(OWN_OBJ) $(CORE_OBJ)
	$(CC) $(LDFLAGS) -o $@ $(OWN_OBJ) $(CORE_OBJ) -lm

# the sketch: the .ino compiled as C++ with Arduino.h included first
$(BUILD)/sketch/$(SKETCH).ino.o: $(SKETCH_INO) $(FW_DIR)/avr.mk $(ID_HEADER)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(OWN_WARN) -x c++ -include Arduino.h -c $< -o $@

$(BUILD)/sketch/%.cpp.o: $(SKETCH_DIR)/%.cpp $(FW_DIR)/avr.mk $(ID_HEADER)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(OWN_WARN) -c $< -o $@

$(BUILD)/lib/%.cpp.o: $(LIB_DIR)/%.cpp $(FW_DIR)/avr.mk $(ID_HEADER)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(OWN_WARN) -c $< -o $@

$(BUILD)/shared/%.cpp.o: $(SHARED_DIR)/%.cpp $(FW_DIR)/avr.mk $(ID_HEADER)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(OWN_WARN) -c $< -o $@

# the Arduino core (its own warnings are not ours)
$(BUILD)/core/%.c.o: $(CORE_DIR)/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -w -c $< -o $@

$(BUILD)/core/%.cpp.o: $(CORE_DIR)/%.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -w -c $< -o $@

$(BUILD)/core/%.S.o: $(CORE_DIR)/%.S
	@mkdir -p $(dir $@)
	$(CC) $(ASFLAGS) -w -c $< -o $@

-include $(OWN_OBJ:.o=.d) $(CORE_OBJ:.o=.d)
