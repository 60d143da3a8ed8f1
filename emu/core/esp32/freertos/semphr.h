// freertos/semphr.h - binary and counting semaphores and mutexes as FreeRTOS
// builds them (queues of zero-size items; esp32_api.cpp), for the sketch's
// one task and its ISRs: a take with ticks to wait blocks the loop task in
// virtual time until an ISR gives or the ticks pass.
#pragma once
#include "queue.h"
typedef QueueHandle_t SemaphoreHandle_t;
#ifdef __cplusplus
SemaphoreHandle_t xSemaphoreCreateCounting(UBaseType_t max, UBaseType_t initial);
#define xSemaphoreCreateBinary() xSemaphoreCreateCounting(1, 0)
#define xSemaphoreCreateMutex() xSemaphoreCreateCounting(1, 1)
#define xSemaphoreCreateRecursiveMutex() xSemaphoreCreateCounting(1, 1)
#define xSemaphoreTake(s, wait) xQueueReceive((s), nullptr, (wait))
#define xSemaphoreTakeRecursive(s, wait) xQueueReceive((s), nullptr, (wait))
#define xSemaphoreTakeFromISR(s, woken) xQueueReceiveFromISR((s), nullptr, (woken))
#define xSemaphoreGive(s) xQueueGenericSend((s), nullptr, 0, queueSEND_TO_BACK)
#define xSemaphoreGiveRecursive(s) xQueueGenericSend((s), nullptr, 0, queueSEND_TO_BACK)
#define xSemaphoreGiveFromISR(s, woken) xQueueGenericSendFromISR((s), nullptr, (woken), queueSEND_TO_BACK)
#define uxSemaphoreGetCount(s) uxQueueMessagesWaiting(s)
#define vSemaphoreDelete(s) vQueueDelete(s)
#endif
