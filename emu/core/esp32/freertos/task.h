// freertos/task.h - the calling task's delays (the sketch's loopTask):
// vTaskDelay is delay() in ticks of 1 ms, in virtual time.
#pragma once
#include "FreeRTOS.h"
#ifdef __cplusplus
void delay(uint32_t ms);
unsigned long millis(void);
void yield(void);
inline void vTaskDelay(TickType_t ticks) { delay((uint32_t)ticks * portTICK_PERIOD_MS); }
inline void vTaskDelayUntil(TickType_t* prev, TickType_t inc) {
  TickType_t now = (TickType_t)millis(), due = *prev + inc;
  if ((int32_t)(due - now) > 0) delay(due - now);
  *prev = due;
}
inline BaseType_t xTaskDelayUntil(TickType_t* prev, TickType_t inc) { vTaskDelayUntil(prev, inc); return pdTRUE; }
inline TickType_t xTaskGetTickCount(void) { return (TickType_t)millis(); }
inline TickType_t xTaskGetTickCountFromISR(void) { return (TickType_t)millis(); }
#define taskYIELD() yield()
#endif
