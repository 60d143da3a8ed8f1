// FreeRTOS queues and semaphores between a hardware-timer ISR and the
// loop task, in virtual time.
hw_timer_t* timer = nullptr;
SemaphoreHandle_t tick;
SemaphoreHandle_t lock;
QueueHandle_t samples;
volatile uint16_t n = 0;

void IRAM_ATTR on_timer() {
  uint16_t v = ++n;
  xQueueSendFromISR(samples, &v, NULL);
  xSemaphoreGiveFromISR(tick, NULL);
}

void setup() {
  Serial.begin(115200);
  tick = xSemaphoreCreateBinary();
  lock = xSemaphoreCreateMutex();
  samples = xQueueCreate(4, sizeof(uint16_t));
  timer = timerBegin(0, 80, true);          // 2.x: 1 MHz
  timerAttachInterrupt(timer, &on_timer, true);
  timerAlarmWrite(timer, 100000, true);     // every 100 ms
  timerAlarmEnable(timer);
}

// defined before its use: with a default argument the IDE adds no prototype
void report(uint16_t v, const char* what = "sample") {
  Serial.printf("%s %u at %lu\n", what, (unsigned)v, millis());
}

void loop() {
  if (xSemaphoreTake(tick, portMAX_DELAY) == pdTRUE) {   // blocks until the ISR gives
    uint16_t v = 0;
    if (xSemaphoreTake(lock, 0) == pdTRUE) {
      while (xQueueReceive(samples, &v, 0) == pdTRUE) report(v);
      xSemaphoreGive(lock);
    }
  }
  if (n == 5) {
    uint16_t v;
    BaseType_t got = xQueueReceive(samples, &v, pdMS_TO_TICKS(50));   // nothing comes in 50 ms
    report(got == pdTRUE ? v : 0, "wait");
    timerAlarmDisable(timer);
    n = 6;
  }
}

