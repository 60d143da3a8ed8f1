// Servo.h - the Arduino Servo library's API (AVR: up to 12 servos on timer1),
// the rig's own: the pulses are recorded as what they are, the pulse width
// in us as a pin event of kind K_SERVO = 4 whenever it changes (attach,
// write, writeMicroseconds), 0 at detach; not as 50 Hz level toggles.
// Limits and mapping as the AVR library 1.1: widths 544..2400 us by
// default (attach's min/max), angles 0..180 mapped onto them, a write()
// value >= 544 taken as microseconds, 1500 us after attach. ROMEO only.
#ifndef Servo_h
#define Servo_h

#include <inttypes.h>

#if !defined(RTOD_BOARD_ROMEO)
#error "Servo.h: the rig models the AVR Servo library (ROMEO) only"
#endif

#define Servo_VERSION 2
#define MIN_PULSE_WIDTH 544
#define MAX_PULSE_WIDTH 2400
#define DEFAULT_PULSE_WIDTH 1500
#define REFRESH_INTERVAL 20000
#define SERVOS_PER_TIMER 12
#define MAX_SERVOS 12
#define INVALID_SERVO 255

class Servo {
 public:
  Servo();
  uint8_t attach(int pin);
  uint8_t attach(int pin, int min, int max);
  void detach();
  void write(int value);
  void writeMicroseconds(int value);
  int read();
  int readMicroseconds();
  bool attached();

 private:
  uint8_t index_;
  int8_t pin_;
  int min_us_, max_us_;
  int us_;
};

#endif
