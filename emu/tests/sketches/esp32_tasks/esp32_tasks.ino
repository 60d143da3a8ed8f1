// FreeRTOS tasks on the HUZZAH32: a producer task feeds loop() through a
// queue every 100 ms, then notifies a higher-priority waiter and deletes itself
// (emu/tests/test_core_esp32_tasks.py)
#include <Arduino.h>
QueueHandle_t q;
TaskHandle_t th;
void producer(void* p) {
  int n = 0;
  for (;;) { n++; xQueueSend(q, &n, portMAX_DELAY); vTaskDelay(100); if (n == 5) { xTaskNotifyGive(th); vTaskDelete(NULL);} }
}
void waiter(void*) {
  uint32_t v = ulTaskNotifyTake(pdTRUE, portMAX_DELAY);
  Serial.printf("notified %u at %lu\n", v, millis());
  vTaskDelete(NULL);
}
void setup() {
  Serial.begin(115200);
  q = xQueueCreate(4, sizeof(int));
  xTaskCreatePinnedToCore(waiter, "w", 2048, NULL, 2, &th, 0);
  xTaskCreate(producer, "p", 2048, NULL, 1, NULL);
}
void loop() {
  int v;
  if (xQueueReceive(q, &v, 1000) == pdTRUE) Serial.printf("got %d at %lu on core %d\n", v, millis(), xPortGetCoreID());
}
