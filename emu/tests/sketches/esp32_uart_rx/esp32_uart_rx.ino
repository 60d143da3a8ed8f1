// onReceive from the UART event task, 10 bytes looped back at 9600 baud on
// two ports (emu/tests/test_core_esp32_tasks.py):
// - Serial1, onReceive(f, true): after the RX timeout of 2 symbols with the
//   line idle, once;
// - Serial2, onReceive(f): begin set the FIFO threshold to 1 byte (9600 is
//   below 57 600 baud), so the callback runs at every byte's stop bit.
volatile unsigned long at_us = 0, first_us2 = 0;
volatile int got = 0, calls2 = 0, got2 = 0;

void onRx() {
  at_us = micros();
  got = Serial1.available();
}

void onRx2() {
  if (!calls2) first_us2 = micros();
  calls2 = calls2 + 1;
  got2 = Serial2.available();
}

void setup() {
  Serial.begin(115200);
  Serial1.begin(9600, SERIAL_8N1, 4, 5);
  Serial2.begin(9600, SERIAL_8N1, 18, 19);
  uart_internal_loopback(1, 4);
  uart_internal_loopback(2, 18);
  Serial1.setRxTimeout(2);
  Serial1.onReceive(onRx, true);
  Serial2.onReceive(onRx2);
  Serial1.write((const uint8_t*)"0123456789", 10);
  Serial2.write((const uint8_t*)"0123456789", 10);
}

void loop() {
  if (got) {
    Serial.printf("%d bytes at %lu us\n", got, at_us);
    got = 0;
  }
  static bool told = false;
  if (!told && millis() >= 50) {
    Serial.printf("Serial2: %d calls, the first at %lu us, %d bytes\n", calls2, first_us2, got2);
    told = true;
  }
  delay(1);
}
