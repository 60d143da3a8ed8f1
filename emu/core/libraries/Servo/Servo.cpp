// Servo.cpp - the Servo API on the rig (contract in Servo.h).
#include "Servo.h"

#include "Arduino.h"
#include "library_state.h"
#include "rtod_core.h"

using namespace rtod;

static uint8_t servo_count = 0;   // as the AVR library: indexes are never reused

Servo::Servo() : index_(INVALID_SERVO), pin_(-1), min_us_(MIN_PULSE_WIDTH), max_us_(MAX_PULSE_WIDTH),
                 us_(DEFAULT_PULSE_WIDTH) {
  if (servo_count < MAX_SERVOS) index_ = servo_count++;
}

uint8_t Servo::attach(int pin) { return attach(pin, MIN_PULSE_WIDTH, MAX_PULSE_WIDTH); }

uint8_t Servo::attach(int pin, int min, int max) {
  if (index_ == INVALID_SERVO || pin < 0 || pin >= kNumPins) return INVALID_SERVO;
  pinMode((uint8_t)pin, OUTPUT);
  mutate();
  pin_ = (int8_t)pin;
  // the AVR library keeps min/max as 4-us steps from the defaults
  min_us_ = MIN_PULSE_WIDTH - ((MIN_PULSE_WIDTH - min) / 4) * 4;
  max_us_ = MAX_PULSE_WIDTH - ((MAX_PULSE_WIDTH - max) / 4) * 4;
  log_pin(pin_, K_SERVO, us_);
  return index_;
}

void Servo::detach() {
  if (pin_ >= 0) {
    mutate();
    log_pin(pin_, K_SERVO, 0);
    pin_ = -1;
  }
  charge(C_digital_write);
}

void Servo::write(int value) {
  if (value < MIN_PULSE_WIDTH) {
    if (value < 0) value = 0;
    if (value > 180) value = 180;
    value = (int)map(value, 0, 180, min_us_, max_us_);
  }
  writeMicroseconds(value);
}

void Servo::writeMicroseconds(int value) {
  if (index_ != INVALID_SERVO) {
    if (value < min_us_) value = min_us_;
    if (value > max_us_) value = max_us_;
    if (value != us_) {
      mutate();
      us_ = value;
      if (pin_ >= 0) log_pin(pin_, K_SERVO, us_);
    }
  }
  charge(C_digital_write);
}

int Servo::read() { return (int)map(readMicroseconds() + 1, min_us_, max_us_, 0, 180); }

int Servo::readMicroseconds() { return index_ == INVALID_SERVO ? 0 : us_; }

bool Servo::attached() { return pin_ >= 0; }
