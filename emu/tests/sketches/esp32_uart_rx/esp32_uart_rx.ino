// onReceive from the UART event task: 10 bytes looped back at 9600 baud,
// the callback after the RX timeout of 2 symbols with the line idle
// (emu/tests/test_core_esp32_tasks.py)
volatile unsigned long at_us = 0;
volatile int got = 0;

void onRx() {
  at_us = micros();
  got = Serial1.available();
}

void setup() {
  Serial.begin(115200);
  Serial1.begin(9600, SERIAL_8N1, 4, 5);
  uart_internal_loopback(1, 4);
  Serial1.setRxTimeout(2);
  Serial1.onReceive(onRx);
  Serial1.write((const uint8_t*)"0123456789", 10);
}

void loop() {
  if (got) {
    Serial.printf("%d bytes at %lu us\n", got, at_us);
    got = 0;
  }
  delay(1);
}
