// freertos/task.h - FreeRTOS tasks on the board in virtual time (tasks.cpp):
// each task is a fiber of the board, scheduled cooperatively (highest
// priority first, equal priorities in turn) at the calls that block or yield
// (delay, vTaskDelay, queue/semaphore waits, notifications, yield, the end of
// each loop() pass). Ticks are 1 ms, in virtual time.
#pragma once
#include "FreeRTOS.h"
#ifdef __cplusplus
void delay(uint32_t ms);
unsigned long millis(void);
void yield(void);

typedef struct rtod_task* TaskHandle_t;
typedef void (*TaskFunction_t)(void*);
typedef enum { eRunning = 0, eReady, eBlocked, eSuspended, eDeleted, eInvalid } eTaskState;
typedef enum { eNoAction = 0, eSetBits, eIncrement, eSetValueWithOverwrite, eSetValueWithoutOverwrite } eNotifyAction;
#define tskIDLE_PRIORITY ((UBaseType_t)0)
#define tskNO_AFFINITY 0x7FFFFFFF
#define configMAX_PRIORITIES 25
#define configMINIMAL_STACK_SIZE 768

BaseType_t xTaskCreatePinnedToCore(TaskFunction_t fn, const char* name, uint32_t stack_depth, void* param,
                                   UBaseType_t priority, TaskHandle_t* created, BaseType_t core_id);
inline BaseType_t xTaskCreate(TaskFunction_t fn, const char* name, uint32_t stack_depth, void* param,
                              UBaseType_t priority, TaskHandle_t* created) {
  return xTaskCreatePinnedToCore(fn, name, stack_depth, param, priority, created, tskNO_AFFINITY);
}
void vTaskDelete(TaskHandle_t task);
void vTaskSuspend(TaskHandle_t task);
void vTaskResume(TaskHandle_t task);
BaseType_t xTaskResumeFromISR(TaskHandle_t task);
TaskHandle_t xTaskGetCurrentTaskHandle(void);
TaskHandle_t xTaskGetHandle(const char* name);
char* pcTaskGetName(TaskHandle_t task);
#define pcTaskGetTaskName pcTaskGetName
UBaseType_t uxTaskPriorityGet(TaskHandle_t task);
void vTaskPrioritySet(TaskHandle_t task, UBaseType_t priority);
eTaskState eTaskGetState(TaskHandle_t task);
UBaseType_t uxTaskGetStackHighWaterMark(TaskHandle_t task);
UBaseType_t uxTaskGetNumberOfTasks(void);
BaseType_t xTaskGetAffinity(TaskHandle_t task);
BaseType_t xPortGetCoreID(void);

// notifications (one slot per task, as configTASK_NOTIFICATION_ARRAY_ENTRIES 1)
BaseType_t xTaskNotify(TaskHandle_t task, uint32_t value, eNotifyAction action);
BaseType_t xTaskNotifyAndQuery(TaskHandle_t task, uint32_t value, eNotifyAction action, uint32_t* prev);
BaseType_t xTaskNotifyFromISR(TaskHandle_t task, uint32_t value, eNotifyAction action, BaseType_t* woken);
BaseType_t xTaskNotifyWait(uint32_t clear_on_entry, uint32_t clear_on_exit, uint32_t* value, TickType_t wait);
BaseType_t xTaskNotifyGive(TaskHandle_t task);
void vTaskNotifyGiveFromISR(TaskHandle_t task, BaseType_t* woken);
uint32_t ulTaskNotifyTake(BaseType_t clear_on_exit, TickType_t wait);
BaseType_t xTaskNotifyStateClear(TaskHandle_t task);

inline void vTaskDelay(TickType_t ticks) {
  if (ticks == 0) yield();
  else delay((uint32_t)ticks * portTICK_PERIOD_MS);
}
inline void vTaskDelayUntil(TickType_t* prev, TickType_t inc) {
  TickType_t now = (TickType_t)millis(), due = *prev + inc;
  if ((int32_t)(due - now) > 0) delay(due - now);
  *prev = due;
}
inline BaseType_t xTaskDelayUntil(TickType_t* prev, TickType_t inc) { vTaskDelayUntil(prev, inc); return pdTRUE; }
inline TickType_t xTaskGetTickCount(void) { return (TickType_t)millis(); }
inline TickType_t xTaskGetTickCountFromISR(void) { return (TickType_t)millis(); }
#define taskYIELD() yield()
#define portYIELD_FROM_ISR(...) ((void)0)
#endif
