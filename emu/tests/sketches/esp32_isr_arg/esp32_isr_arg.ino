// attachInterruptArg (arduino-esp32): the handler gets its argument.
struct Counter {
  volatile uint32_t n;
};
Counter falls = {0};

void IRAM_ATTR on_fall(void* arg) { static_cast<Counter*>(arg)->n++; }

void setup() {
  Serial.begin(115200);
  pinMode(23, INPUT_PULLUP);
  attachInterruptArg(23, on_fall, &falls, FALLING);
}

void loop() {
  delay(1000);
  Serial.printf("falls=%u\n", (unsigned)falls.n);
  if (falls.n >= 3) detachInterrupt(23);
}
