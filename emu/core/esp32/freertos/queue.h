// freertos/queue.h - FreeRTOS queues for the sketch's one task (loopTask)
// and its ISRs (esp32_api.cpp): a blocking send/receive waits in virtual
// time until an ISR (a timer, a pin) makes room or an item, or the ticks
// pass. Other tasks are not modelled (xTaskCreate is not declared).
#pragma once
#include "FreeRTOS.h"
typedef struct rtod_queue* QueueHandle_t;
#define queueSEND_TO_BACK 0
#define queueSEND_TO_FRONT 1
#define queueOVERWRITE 2
#define errQUEUE_EMPTY ((BaseType_t)0)
#define errQUEUE_FULL ((BaseType_t)0)
#ifdef __cplusplus
QueueHandle_t xQueueCreate(UBaseType_t length, UBaseType_t item_size);
void vQueueDelete(QueueHandle_t q);
BaseType_t xQueueGenericSend(QueueHandle_t q, const void* item, TickType_t wait, BaseType_t pos);
BaseType_t xQueueGenericSendFromISR(QueueHandle_t q, const void* item, BaseType_t* woken, BaseType_t pos);
BaseType_t xQueueReceive(QueueHandle_t q, void* buf, TickType_t wait);
BaseType_t xQueueReceiveFromISR(QueueHandle_t q, void* buf, BaseType_t* woken);
BaseType_t xQueuePeek(QueueHandle_t q, void* buf, TickType_t wait);
UBaseType_t uxQueueMessagesWaiting(QueueHandle_t q);
UBaseType_t uxQueueMessagesWaitingFromISR(QueueHandle_t q);
UBaseType_t uxQueueSpacesAvailable(QueueHandle_t q);
BaseType_t xQueueReset(QueueHandle_t q);
#define xQueueSend(q, item, wait) xQueueGenericSend((q), (item), (wait), queueSEND_TO_BACK)
#define xQueueSendToBack(q, item, wait) xQueueGenericSend((q), (item), (wait), queueSEND_TO_BACK)
#define xQueueSendToFront(q, item, wait) xQueueGenericSend((q), (item), (wait), queueSEND_TO_FRONT)
#define xQueueOverwrite(q, item) xQueueGenericSend((q), (item), 0, queueOVERWRITE)
#define xQueueSendFromISR(q, item, woken) xQueueGenericSendFromISR((q), (item), (woken), queueSEND_TO_BACK)
#define xQueueSendToBackFromISR(q, item, woken) xQueueGenericSendFromISR((q), (item), (woken), queueSEND_TO_BACK)
#define xQueueSendToFrontFromISR(q, item, woken) xQueueGenericSendFromISR((q), (item), (woken), queueSEND_TO_FRONT)
#define xQueueOverwriteFromISR(q, item, woken) xQueueGenericSendFromISR((q), (item), (woken), queueOVERWRITE)
#endif
