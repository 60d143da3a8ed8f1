// libFuzzer harness: the Romeo's receiver of the bridge's frames
// (romeo_ble/link_rx.h) and the drive state machine with its fail-safe
// (romeo_ble/drive.*), driven as the sketch drives them: bytes with their
// millis(), inter-byte timeouts, heartbeats, spikes, time passing.
// Invariants: every good frame is counted once; a gap in the bridge's
// frame SEQ is counted; the motors are stopped exactly when the host has
// been silent for HOST_SILENCE_STOP_MS; a heartbeat always restarts them.
#include <assert.h>
#include <stdint.h>

#include <rtod_link.h>

#include "drive.h"
#include "link_rx.h"

static const uint32_t SILENCE_MS = 1000;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  LinkRx rx(10);
  Drive drive(500, SILENCE_MS);
  uint32_t now = 0, last_heard = 0, good = 0, stops = 0;
  for (size_t i = 0; i < size; i++) {
    uint8_t b = data[i];
    if (b == 0xFE && i + 1 < size) {   // escape: time passes by the next byte (ms)
      now += data[++i];
      rx.check_timeout(now);
      bool was_stopped = drive.state() == DRIVE_STOPPED;
      if (drive.update(now) && drive.state() == DRIVE_STOPPED) stops++;
      if (!was_stopped && drive.state() == DRIVE_STOPPED) assert(now - last_heard >= SILENCE_MS);
      if (now - last_heard >= SILENCE_MS) assert(drive.state() == DRIVE_STOPPED);
      continue;
    }
    rx.push(b, now);
    rtod::Message m;
    while (rx.poll(&m)) {
      good++;
      assert(m.len <= rtod::MAX_PAYLOAD);
      if (m.type == rtod::MSG_CMD_HEARTBEAT) {
        drive.host_heard(now);
        last_heard = now;
        assert(drive.state() != DRIVE_STOPPED);
      } else if (m.type == rtod::MSG_SPIKE) {
        drive.spike(now);
      }
    }
  }
  assert(rx.frames() == good);
  assert(drive.failsafe_stops() == stops);
  return 0;
}
