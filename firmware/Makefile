# Firmware builds. Default: both Romeo BLE images (production and test) and
# the three-sonar robot's (romeo_multi) for the real ATmega328P, each
# size-checked (see avr.mk and check_size.py).
#
#   make -C firmware            # build/romeo_ble/romeo_ble.hex, build/romeo_ble_test/romeo_ble_test.hex
#   make -C firmware test       # native unit tests + AVR build test (pytest)
#   make -C firmware clean

FW_DIR := $(patsubst %/,%,$(dir $(abspath $(lastword $(MAKEFILE_LIST)))))
PYTHON ?= python3
BUILD_ROOT ?= $(FW_DIR)/build
export BUILD_ROOT

.PHONY: all romeo_ble romeo_ble_test romeo_multi test clean
all: romeo_ble romeo_ble_test romeo_multi

romeo_ble:
	$(MAKE) -f $(FW_DIR)/avr.mk IMAGE=romeo_ble IMAGE_DEFS=

romeo_ble_test:
	$(MAKE) -f $(FW_DIR)/avr.mk IMAGE=romeo_ble_test IMAGE_DEFS=-DRTOD_TEST_BUILD=1

romeo_multi:
	$(MAKE) -f $(FW_DIR)/avr.mk IMAGE=romeo_multi SKETCH=romeo_multi SHARED=romeo_ble IMAGE_DEFS=

test:
	cd $(FW_DIR)/.. && $(PYTHON) -m pytest firmware/tests -q

clean:
	rm -rf $(BUILD_ROOT)
