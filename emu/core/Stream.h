// Stream.h - Arduino Stream (native core): the subset sketches use.
#ifndef Stream_h
#define Stream_h
#include "Print.h"

class Stream : public Print {
 public:
  Stream() : timeout_ms_(1000) {}
  virtual int available() = 0;
  virtual int read() = 0;
  virtual int peek() = 0;
  void setTimeout(unsigned long timeout) { timeout_ms_ = timeout; }
  unsigned long getTimeout(void) { return timeout_ms_; }
  // Busy-waits on millis() like the real timedRead (so it costs virtual time).
  size_t readBytes(char* buffer, size_t length);
  size_t readBytes(uint8_t* buffer, size_t length) { return readBytes((char*)buffer, length); }

 protected:
  int timedRead();
  unsigned long timeout_ms_;
};
#endif
